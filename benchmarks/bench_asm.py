"""Active Shape Model search on IMM (persons 01-30 / 31-40) and 300-W LFPW: accuracy and speed.

Run from anywhere: ``python benchmarks/bench_asm.py [--datasets imm,lfpw] [--json out.json]``

Starts are the shared perturbed boxes in ../shared/data/boxes/; errors are
normalised by the ground-truth face size (DESIGN.md), failure = error > 0.05.
Speed: median wall time of one ``fit`` (gray image given, no history), single
process, after one warm-up fit.
"""

import argparse
import json
import time

import numpy as np

import aam
from aam.asm import ASM
from aam.evaluation import interocular_error, normalised_error, summarise_errors
from _common import imm_split as imm, lfpw_split as lfpw


def evaluate(model, test, boxes, repeats=3):
    grays = [aam.validation.as_gray(im) for im in test.images]
    model.fit(grays[0], box=boxes[0], keep_history=False)
    errors, start_errors, interocular, times = [], [], [], []
    for g, box, truth in zip(grays, boxes, test.shapes):
        best = np.inf
        for _ in range(repeats):           # the least disturbed of a few runs (shared machine)
            t0 = time.perf_counter()
            result = model.fit(g, box=box, keep_history=False)
            best = min(best, time.perf_counter() - t0)
        times.append(1e3 * best)
        errors.append(normalised_error(result.points, truth))
        start_errors.append(normalised_error(result.initial_points, truth))
        if len(truth) == 68:
            interocular.append(interocular_error(result.points, truth))
    row = summarise_errors(errors)
    row["start_mean"] = float(np.mean(start_errors))
    row["interocular_mean"] = float(np.mean(interocular)) if interocular else None
    row["median_ms"] = float(np.median(times))
    row["fits_per_s"] = 1e3 / row["median_ms"]
    row["errors"] = [float(e) for e in errors]
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--datasets", default="imm,lfpw")
    parser.add_argument("--repeats", type=int, default=3, help="timed fits per image (the fastest counts)")
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = {}
    for name in args.datasets.split(","):
        train, test, boxes = {"imm": imm, "lfpw": lfpw}[name]()
        t0 = time.perf_counter()
        model = ASM.train(train.images, train.shapes, contours=train.contours)
        print(f"{name}: trained on {len(train)} images in {time.perf_counter() - t0:.1f} s: {model}")
        rows[name] = evaluate(model, test, boxes, args.repeats)
    print("\n| data | test images | start mean | mean | median | fail (>0.05) | inter-ocular mean "
          "| median fit | fits/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, r in rows.items():
        io = f"{r['interocular_mean']:.4f}" if r["interocular_mean"] is not None else "-"
        print(f"| {name} | {r['n']} | {r['start_mean']:.4f} | {r['mean']:.4f} | {r['median']:.4f} "
              f"| {r['failure_rate']:.3f} | {io} | {r['median_ms']:.2f} ms | {r['fits_per_s']:.0f} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
