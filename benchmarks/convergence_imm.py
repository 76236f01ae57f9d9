"""Convergence experiment on IMM in the manner of Matthews & Baker (2004).

For growing start perturbations (shift of m face sizes in a random direction,
scale exp(+-m)), the fraction of fits that converge (final error < 0.02, and
< 0.04 since a generic model's error on unseen persons rarely goes below
0.02), per fitter, on the 60 test images of persons 31-40, and on 60 images
of training persons (the person-specific setting of Matthews & Baker); the
same starts for every fitter (the ASM too). Prints tables and writes the plots.

Run: ``python benchmarks/convergence_imm.py [--out convergence_imm.png] [--trials 1]``
"""

import argparse

import numpy as np

import aam
from aam.evaluation import convergence_experiment
from aam.plots import plot_convergence
from _common import dump, imm_split


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="convergence_imm.png")
    parser.add_argument("--json")
    parser.add_argument("--trials", type=int, default=1)
    args = parser.parse_args()
    train, test, _ = imm_split()
    model = aam.AAM.train(train.images, train.shapes, contours=train.contours, detector=False)
    magnitudes = np.round(np.arange(0.0, 0.31, 0.05), 2)
    asm = aam.ASM.train(train.images, train.shapes, contours=train.contours)
    # the update rules alone (one start, no start regression), then the default fit
    methods = {"poic": {"method": "poic", "n_starts": 1, "regress": False},
               "sic": {"method": "sic", "n_starts": 1, "regress": False},
               "aic": {"method": "aic", "n_starts": 1, "regress": False},
               "aic, 45 starts": {"method": "aic", "regress": False},
               "aic, default (start regression, 5 starts)": {"method": "aic"},
               "asm": (asm, {})}
    seen = train.subset(list(range(0, len(train), 3)))          # 60 images of training persons
    report = {}
    for label, data in (("test persons 31-40", test), ("training persons (person-specific)", seen)):
        result = convergence_experiment(model, data.images, data.shapes, magnitudes, methods,
                                        n_trials=args.trials, seed=0, thresholds=(0.02, 0.04), progress=True)
        report[label] = result
        for t in result["thresholds"]:
            print(f"\nIMM, {label}: fraction of fits with final error < {t:g}\n")
            print("| perturbation | " + " | ".join(methods) + " |")
            print("| --- |" + " --- |" * len(methods))
            for i, m in enumerate(result["magnitudes"]):
                print(f"| {m:.2f} | " + " | ".join(f"{result['converged'][t][k][i]:.2f}" for k in methods) + " |")
        out = args.out if label.startswith("test") else args.out.replace(".png", "_train.png")
        plot_convergence(result, out, title=f"IMM, {label}: fraction converged")
        print(f"\nplot written to {out}")
    dump(args.json, report)


if __name__ == "__main__":
    main()
