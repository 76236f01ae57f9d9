"""AAM training time on IMM (persons 01-30, 180 images): this tree against its two earlier ways, same run.

Run: ``python benchmarks/train_speed.py [--rounds 1] [--blas-threads N]``

- *before*: the detector relation from ``best_match(detect_faces(...))`` (BlazeFace's
  two networks on every 640x480 image) and the start regression's views made again on
  each of its passes (``HELD_VIEW_BYTES = 0``);
- *now*: :func:`aam.detection.detect_face_of` (the long-range network only where the
  short-range match is not sure) and the views held (up to ``HELD_VIEW_BYTES``).

Both give the same model, array for array, which the script checks. ``--blas-threads``
limits OpenBLAS (threadpoolctl) for both sides: on a loaded machine its threads fight
over the cores (the SVDs of training took 20 s with 2 threads, 1 s with one, under load 7).
"""

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

import aam
import aam.boxes
import aam.model
from _common import imm_split
from aam.detection import best_match, detect_faces


def _old_detect_face_of(image, reference, *, detector):
    return best_match(detect_faces(image, detector=detector), reference)


def train(data, old):
    saved = aam.boxes.detect_face_of, aam.model.HELD_VIEW_BYTES
    if old:
        aam.boxes.detect_face_of, aam.model.HELD_VIEW_BYTES = _old_detect_face_of, 0
    try:
        t0 = time.perf_counter()
        model = aam.AAM.train(data.images, data.shapes, contours=data.contours)
        return time.perf_counter() - t0, model
    finally:
        aam.boxes.detect_face_of, aam.model.HELD_VIEW_BYTES = saved


def same_model(a, b):
    """Every array of the two models' files equal, and their metadata but the training time."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        a.save(os.path.join(tmp, "a.npz"))
        b.save(os.path.join(tmp, "b.npz"))
        with np.load(os.path.join(tmp, "a.npz")) as fa, np.load(os.path.join(tmp, "b.npz")) as fb:
            if sorted(fa.files) != sorted(fb.files):
                return False
            for k in fa.files:
                x, y = fa[k], fb[k]
                if x.dtype.kind == "U":           # the JSON metadata: all but training_seconds
                    x, y = (str(v).replace(str(m.meta["training_seconds"]), "T") for v, m in ((x, a), (y, b)))
                    if x != y:
                        return False
                elif not np.array_equal(x, y):
                    return False
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--blas-threads", type=int, default=None)
    args = parser.parse_args()
    train_set, _, _ = imm_split()
    rows = {"before": [], "now": []}
    limits = threadpool_limits(args.blas_threads, user_api="blas") if args.blas_threads else None
    models = {}
    for _ in range(args.rounds):
        for name in ("before", "now"):
            load = os.getloadavg()[0]
            seconds, models[name] = train(train_set, old=name == "before")
            rows[name].append((seconds, load))
    if limits is not None:
        limits.restore_original_limits()
    print(f"\nAAM.train on IMM ({len(train_set)} images, 640x480), {args.rounds} round(s), BLAS threads "
          f"{args.blas_threads or 'default'}; load average (1 min) at each start\n")
    print("| training | median time | times | load |")
    print("| --- | --- | --- | --- |")
    for name, r in rows.items():
        print(f"| {name} | {np.median([t for t, _ in r]):.1f} s | {', '.join(f'{t:.1f}' for t, _ in r)} | "
              f"{', '.join(f'{l:.1f}' for _, l in r)} |")
    ratio = np.median([t for t, _ in rows["before"]]) / np.median([t for t, _ in rows["now"]])
    print(f"\nbefore / now: {ratio:.2f}x; the same model: {same_model(models['before'], models['now'])}")


if __name__ == "__main__":
    main()
