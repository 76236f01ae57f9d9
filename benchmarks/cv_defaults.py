"""Cross-validation of AAM defaults inside the training sets (never the test persons).

IMM: persons 01-30 in 3 folds of 10 persons; LFPW: the 805 trainset images in
3 interleaved folds. Each fold's model is trained on the other two folds and
fitted from seeded perturbed landmark boxes (the evaluation protocol's start
distribution). Prints the mean / median error, failure rate (> 0.05) and the
median fit time per setting.

Run: ``python benchmarks/cv_defaults.py imm|lfpw [--method aic] [--seed 100]
[--train 'frame_pixels=10000, scales=(0.25, 0.5, 1.0)'] [--fit 'n_appearance=(30, 30)' ...]``

Each ``--train`` is a set of ``AAM.train`` keywords (one model per fold each;
the empty set is the library's defaults); each ``--fit`` a set of
``AAM.fit`` keywords, evaluated on every ``--train`` setting.
"""

import argparse
import ast
import time

import numpy as np

import aam
from aam.evaluation import normalised_error, perturbed_box
from _common import imm_split, lfpw_split


def keywords(text):
    """``"a=1, b=(2, 3)"`` -> ``{"a": 1, "b": (2, 3)}`` (literals only)."""
    call = ast.parse(f"f({text})", mode="eval").body
    return {k.arg: ast.literal_eval(k.value) for k in call.keywords}


def folds_of(split):
    if split == "imm":
        train, _, _ = imm_split()
        persons = np.array([int(name[:2]) for name in train.names])
        return train, (persons - 1) // 10
    train, _, _ = lfpw_split()
    return train, np.arange(len(train)) % 3


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("split", choices=("imm", "lfpw"))
    parser.add_argument("--method", default="aic")
    parser.add_argument("--seed", type=int, default=100, help="boxes of fold k are drawn with seed + k")
    parser.add_argument("--train", action="append", default=None)
    parser.add_argument("--fit", action="append", default=None)
    args = parser.parse_args()
    train, folds = folds_of(args.split)
    grays = [aam.validation.as_gray(im) for im in train.images]
    print("| train | fit | mean | median | fail | median fit |\n| --- | --- | --- | --- | --- | --- |")
    for train_text in args.train or [""]:
        models = []
        for fold in range(3):
            idx = np.flatnonzero(folds != fold)
            models.append(aam.AAM.train([grays[i] for i in idx], [train.shapes[i] for i in idx],
                                        contours=train.contours, detector=False, **keywords(train_text)))
        for fit_text in args.fit or [""]:
            options = {"method": args.method, "keep_history": False, **keywords(fit_text)}
            errors, times = [], []
            for fold, model in enumerate(models):
                held = np.flatnonzero(folds == fold)
                rng = np.random.default_rng(args.seed + fold)
                boxes = [perturbed_box(train.shapes[i], rng) for i in held]
                model.fit(grays[held[0]], box=boxes[0], **options)           # warm-up
                for i, box in zip(held, boxes):
                    t0 = time.perf_counter()
                    result = model.fit(grays[i], box=box, **options)
                    times.append(1e3 * (time.perf_counter() - t0))
                    errors.append(normalised_error(result.points, train.shapes[i]))
            e = np.array(errors)
            print(f"| {train_text or 'defaults'} | {fit_text or 'defaults'} | {e.mean():.4f} | {np.median(e):.4f} | "
                  f"{np.mean(e > 0.05):.3f} | {np.median(times):.1f} ms |", flush=True)


if __name__ == "__main__":
    main()
