"""Convergence experiment on IMM in the manner of Matthews & Baker (2004).

For growing start perturbations (shift of m face sizes in a random direction,
scale exp(+-m)), the fraction of fits that converge (final error < 0.02),
per fitter, on the 60 test images of persons 31-40; the same starts for every
fitter. Prints a table and writes ``convergence_imm.png``.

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
    magnitudes = np.round(np.arange(0.0, 0.21, 0.03), 2)
    methods = {"poic": {"method": "poic", "n_starts": 1}, "sic": {"method": "sic", "n_starts": 1},
               "aic": {"method": "aic", "n_starts": 1}, "aic, 27 starts": {"method": "aic", "n_starts": 27}}
    result = convergence_experiment(model, test.images, test.shapes, magnitudes, methods,
                                    n_trials=args.trials, seed=0, progress=True)
    print("\n| perturbation | " + " | ".join(methods) + " |")
    print("| --- |" + " --- |" * len(methods))
    for i, m in enumerate(result["magnitudes"]):
        print(f"| {m:.2f} | " + " | ".join(f"{result[k][i]:.2f}" for k in methods) + " |")
    plot_convergence(result, args.out, title="IMM, persons 31-40: fraction converged")
    print(f"\nplot written to {args.out}")
    dump(args.json, result)


if __name__ == "__main__":
    main()
