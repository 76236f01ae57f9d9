"""AAM training time on IMM (persons 01-30, 180 images): this tree against its earlier ways, same run.

Run: ``python benchmarks/train_speed.py [--rounds 1]``, or
``python benchmarks/train_speed.py --jobs 2 [--limit N] [--rounds 1]`` for ``AAM.train(jobs=2)`` against
``jobs=1`` on the 300-W LFPW trainset (805 images), alternating in each round, with the machine's load
(``os.getloadavg``) before and after each training and, before each round, its spare parallelism
(``batch_fit.parallelism``: the work 2 busy processes do against 1 in the same time, the most
``jobs=2`` can gain at that moment); the two models are checked to be the same, array for array.

- *before*: BLAS on its default threads, the detector relation from
  ``best_match(detect_faces(...))`` (BlazeFace's two networks on every 640x480 image),
  and the start regression's views made again on each of its passes (``HELD_VIEW_BYTES = 0``);
- *one BLAS thread*: the same on one BLAS thread (:mod:`aam.threads`);
- *now*: one BLAS thread, :func:`aam.detection.detect_face_of` (the long-range network
  only where the short-range match is not sure) and the views held (up to ``HELD_VIEW_BYTES``).

All three share what this tree does without a switch: the texture PCAs through the samples' Gram
matrix, Procrustes analysis in one pass over the shapes, the detector's relation on at most
``DETECTOR_IMAGES`` images (IMM's 180 are all of them).

The last two give the same model, array for array, which the script checks; against
*before* the arrays differ in their last bits (the BLAS threads), and the IMM test errors
from the shared perturbed boxes are compared.
"""

import argparse
import os
import time

import numpy as np

import aam
import aam.training_passes
from _common import evaluate, imm_split, lfpw_split
from batch_fit import parallelism
from aam.detection import best_match, detect_faces


def _old_detect_face_of(image, reference, *, detector):
    return best_match(detect_faces(image, detector=detector), reference)


def train(data, old, threads_default=False):
    saved = aam.training_passes.detect_face_of, aam.training_passes.HELD_VIEW_BYTES
    if old:                                      # the training's per-image work calls aam.training_passes's name
        aam.training_passes.detect_face_of, aam.training_passes.HELD_VIEW_BYTES = _old_detect_face_of, 0
    unlimited = aam.AAM.train.__func__.__wrapped__           # AAM.train without its one BLAS thread
    try:
        t0 = time.perf_counter()
        if threads_default:
            model = unlimited(aam.AAM, data.images, data.shapes, contours=data.contours)
        else:
            model = aam.AAM.train(data.images, data.shapes, contours=data.contours)
        return time.perf_counter() - t0, model
    finally:
        aam.training_passes.detect_face_of, aam.training_passes.HELD_VIEW_BYTES = saved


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


def compare_jobs(jobs, rounds, limit):
    """AAM.train on LFPW's trainset with `jobs` processes against one, alternating, same run."""
    data = lfpw_split()[0]
    images, shapes = data.images[:limit], data.shapes[:limit]
    rows, models, spare = {1: [], jobs: []}, {}, []
    for _ in range(rounds):
        spare.append(parallelism())
        for j in (1, jobs):
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            models[j] = aam.AAM.train(images, shapes, contours=data.contours, jobs=j)
            rows[j].append((time.perf_counter() - t0, load, os.getloadavg()[0]))
    print(f"\nAAM.train on LFPW trainset ({len(images)} images), {rounds} round(s), jobs={jobs} against jobs=1; "
          f"load average (1 min) before -> after each training\n")
    print("| jobs | median time | times | load |")
    print("| --- | --- | --- | --- |")
    for j, r in rows.items():
        print(f"| {j} | {np.median([t for t, _, _ in r]):.1f} s | {', '.join(f'{t:.1f}' for t, _, _ in r)} | "
              f"{', '.join(f'{a:.1f} -> {b:.1f}' for _, a, b in r)} |")
    t = {j: np.median([s for s, _, _ in r]) for j, r in rows.items()}
    print(f"\njobs={jobs} / jobs=1 speed-up: {t[1] / t[jobs]:.2f}x; the machine's spare parallelism (2 busy "
          f"processes / 1, before each round): {', '.join(f'{v:.2f}x' for v in spare)}; "
          f"the same model: {same_model(models[1], models[jobs])}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=None, help="compare jobs=N against 1 on LFPW instead")
    parser.add_argument("--limit", type=int, default=None, help="with --jobs: the first N LFPW images")
    args = parser.parse_args()
    if args.jobs is not None:
        return compare_jobs(args.jobs, args.rounds, args.limit)
    train_set, test, boxes = imm_split()
    ways = {"before": dict(old=True, threads_default=True), "one BLAS thread": dict(old=True),
            "now": dict(old=False)}
    rows, models = {name: [] for name in ways}, {}
    for _ in range(args.rounds):
        for name, how in ways.items():
            load = os.getloadavg()[0]
            seconds, models[name] = train(train_set, **how)
            rows[name].append((seconds, load))
    print(f"\nAAM.train on IMM ({len(train_set)} images, 640x480), {args.rounds} round(s); "
          f"load average (1 min) at each start; IMM test errors from the shared perturbed boxes\n")
    print("| training | median time | times | load | test mean error | median |")
    print("| --- | --- | --- | --- | --- | --- |")
    errors = {}
    for name, r in rows.items():
        e = evaluate(models[name], test, boxes)
        errors[name] = np.array(e["errors"])
        print(f"| {name} | {np.median([t for t, _ in r]):.1f} s | {', '.join(f'{t:.1f}' for t, _ in r)} | "
              f"{', '.join(f'{l:.1f}' for _, l in r)} | {e['mean']:.5f} | {e['median']:.5f} |")
    t = {name: np.median([s for s, _ in r]) for name, r in rows.items()}
    print(f"\nbefore / now: {t['before'] / t['now']:.2f}x (one BLAS thread alone: {t['before'] / t['one BLAS thread']:.2f}x); "
          f"'one BLAS thread' and 'now' the same model: {same_model(models['one BLAS thread'], models['now'])}; "
          f"largest per-image test error change before -> now: {np.abs(errors['before'] - errors['now']).max():.2g}")


if __name__ == "__main__":
    main()
