"""Training memory: AAM.train's peak memory on 4x the images, and the batched texture PCA against the exact one.

Run: ``python benchmarks/train_memory.py [--small 800] [--large 3200] [--compare TREE] [--skip-real]``

1. *Memory*: synthetic faces (``aam.synthetic.write_dataset``, 256 x 256 JPEG, written once to ``--cache``),
   trained from their folder with the default options, each size in a fresh process; the peak resident
   memory (``ru_maxrss``), the process's memory before training (imports and the listing), the time, and
   the mean error of aic on 100 other synthetic faces from perturbed boxes. ``--compare TREE`` runs the
   same for an earlier tree on ``PYTHONPATH``, which is handed every image in memory (as its
   ``AAM.train(images, shapes)`` needed).
2. *Accuracy*: IMM (persons 01-30 / 31-40) and the LFPW trainset / testset, each trained twice in one
   process, the textures held and their PCA exact (the default up to ``HELD_TEXTURE_BYTES``), and with
   ``HELD_TEXTURE_BYTES = HELD_VIEW_BYTES = 0``: every texture PCA batched
   (:class:`aam.incremental_pca.IncrementalPCA`) and every start view made again on each pass. Test errors
   from the shared perturbed boxes, aic and poic.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent


def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def child(folder, n, test_folder, in_memory):
    """Train on the first `n` faces of `folder` in this process; print a JSON line of its figures."""
    import aam
    from aam.evaluation import normalised_error, perturbed_box
    data = aam.load_dataset(folder, read_images=False).subset(range(n))
    before = _rss_mb()
    t0 = time.perf_counter()
    if in_memory:
        model = aam.AAM.train(data.images, data.shapes, contours=data.contours)
    else:
        model = aam.AAM.train(data)
    seconds = time.perf_counter() - t0
    peak = _rss_mb()
    test = aam.load_dataset(test_folder)
    rng = np.random.default_rng(1)
    errors = [normalised_error(model.fit(image, box=perturbed_box(truth, rng), method="aic").points, truth)
              for image, truth in test]
    print(json.dumps({"n": n, "before_mb": before, "peak_mb": peak, "seconds": seconds,
                      "aic": float(np.mean(errors))}))


def memory(args):
    from aam.synthetic import write_dataset
    train, test = Path(args.cache) / "train", Path(args.cache) / "test"
    if len(list(train.glob("*.pts"))) < args.large:
        print(f"writing {args.large} synthetic faces to {train} (once)", file=sys.stderr)
        write_dataset(train, args.large, seed=0, progress=True)
    if len(list(test.glob("*.pts"))) < 100:
        write_dataset(test, 100, seed=1)
    trees = [("this tree", str(HERE.parent), False)]
    if args.compare:
        trees.append((f"{args.compare}", args.compare, True))
    rows = []
    for label, tree, in_memory in trees:
        for n in (args.small, args.large):
            env = dict(os.environ, PYTHONPATH=tree)
            out = subprocess.run([sys.executable, __file__, "--child", str(train), str(n), str(test)]
                                 + (["--in-memory"] if in_memory else []),
                                 env=env, capture_output=True, text=True, cwd="/tmp")
            if out.returncode:
                sys.exit(f"{label}, {n} faces: failed\n{out.stderr}")
            row = json.loads(out.stdout.strip().splitlines()[-1])
            row["tree"] = label
            rows.append(row)
            print(f"  {label}: {n} faces, peak {row['peak_mb']:.0f} MB, {row['seconds']:.1f} s", file=sys.stderr)
    print("\n| tree | faces | before training | peak | peak / smaller set's | training s | aic error (synthetic) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        base = next(r for r in rows if r["tree"] == row["tree"] and r["n"] == args.small)
        print(f"| {row['tree']} | {row['n']} | {row['before_mb']:.0f} MB | {row['peak_mb']:.0f} MB | "
              f"{row['peak_mb'] / base['peak_mb']:.2f} | {row['seconds']:.1f} | {row['aic']:.4f} |")


def accuracy():
    import aam
    import aam.training_passes
    from _common import evaluate, imm_split, lfpw_split
    print("\n| data | textures | aic | poic | training s |")
    print("| --- | --- | --- | --- | --- |")
    for name, split in (("IMM", imm_split), ("LFPW", lfpw_split)):
        train, test, boxes = split()
        images = train.images
        saved = aam.training_passes.HELD_TEXTURE_BYTES, aam.training_passes.HELD_VIEW_BYTES
        for label, held in (("held, exact PCA", saved), ("batched PCA, views made again", (0, 0))):
            aam.training_passes.HELD_TEXTURE_BYTES, aam.training_passes.HELD_VIEW_BYTES = held
            try:
                t0 = time.perf_counter()
                model = aam.AAM.train(images, train.shapes, contours=train.contours)
                seconds = time.perf_counter() - t0
            finally:
                aam.training_passes.HELD_TEXTURE_BYTES, aam.training_passes.HELD_VIEW_BYTES = saved
            errors = {m: evaluate(model, test, boxes, method=m)["mean"] for m in ("aic", "poic")}
            print(f"| {name} | {label} | {errors['aic']:.5f} | {errors['poic']:.5f} | {seconds:.1f} |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=800)
    parser.add_argument("--large", type=int, default=3200)
    parser.add_argument("--cache", default="/tmp/aam_train_memory")
    parser.add_argument("--compare", metavar="TREE", help="an earlier tree, handed the images in memory")
    parser.add_argument("--skip-real", action="store_true", help="only the memory part")
    parser.add_argument("--skip-memory", action="store_true", help="only the accuracy part")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--in-memory", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), args.child[2], args.in_memory)
        return
    if not args.skip_memory:
        memory(args)
    if not args.skip_real:
        accuracy()


if __name__ == "__main__":
    main()
