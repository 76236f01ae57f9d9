"""AAM fitting on 300-W LFPW (805 train / 224 test, 68 points), intensities against IGO.

Run: ``python benchmarks/bench_lfpw.py [--features igo,intensity] [--json out.json]``

Starts are the shared perturbed boxes (../shared/data/boxes/lfpw_test_perturbed.json);
normalised error as in DESIGN.md (also the inter-ocular variant).
"""

import argparse
import time

import aam
from _common import dump, evaluate, lfpw_split, no_fitting, table


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--features", default="igo,intensity")
    parser.add_argument("--methods", default="aic,sic,poic")
    parser.add_argument("--json")
    args = parser.parse_args()
    train, test, boxes = lfpw_split()
    rows = {}
    for features in args.features.split(","):
        t0 = time.perf_counter()
        model = aam.AAM.train(train.images, train.shapes, contours=train.contours, features=features)
        print(f"{features}: trained on {len(train)} images in {time.perf_counter() - t0:.0f} s: {model}")
        if not rows:
            rows["no fitting (mean shape in the box)"] = no_fitting(model, test, boxes)
        for method in args.methods.split(","):
            row = evaluate(model, test, boxes, method=method)
            rows[f"{method}, {features}"] = row
            if features == "igo":
                rows[f"{method}, {features}, 45-start search without the start regression"] = evaluate(
                    model, test, boxes, method=method, regress=False)
    asm = aam.ASM.train(train.images, train.shapes, contours=train.contours)
    rows["asm (Active Shape Model)"] = evaluate(asm, test, boxes)
    print(table(rows, "300-W LFPW testset, starts from ../shared/data/boxes/lfpw_test_perturbed.json"))
    dump(args.json, rows)


if __name__ == "__main__":
    main()
