"""Choosing how a fit from a box searches (start scales, finalists) on held-out training faces, never the test set.

Run: ``python benchmarks/cv_face68_search.py --cache DIR [--folds 1,2,3] [--variants "box alone;..."]``

Three folds of the bundled face68 model's training set (LFPW ``trainset`` +
HELEN ``trainset``): 1 holds out every fifth HELEN face from the fifth on
(174, the split of ``cv_face68.py``), 2 every fifth from the first (174),
3 every fifth LFPW ``trainset`` face from the third (161). Each fold's model
is trained, mirrored, on the rest (as ``tools/models/build_face68.py``
trains the bundled one; kept in ``--cache`` and reused, about 5-10 minutes
each here), and fits its held-out faces from perturbed boxes drawn as the
evaluation protocol draws them (seed 1), aic with the model's fit defaults.
Each variant is a set of ``Fitter.fit`` options (the start search's, or the shape prior's weight); the table gives the mean,
median and failure rate (> 0.05) per fold and the median fit time (the
variants alternate on every face; times are for comparing within a run).
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import aam  # noqa: E402
from aam.evaluation import normalised_error, perturbed_box, summarise_errors  # noqa: E402
from aam.mirroring import mirrored  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"

#: name -> Fitter.fit options
VARIANTS = {
    "box alone": {"start_scales": 1.0, "n_finalists": 1},
    "box alone, 3 finalists": {"start_scales": 1.0, "n_finalists": 3},
    "scales 1, 0.85": {"start_scales": (1.0, 0.85), "n_finalists": 1},
    "scales 1, 0.9, 1.1": {"start_scales": (1.0, 0.9, 1.1), "n_finalists": 1},
    "scales 0.85, 1.15": {"start_scales": (0.85, 1.15), "n_finalists": 1},
    "scales 0.85, 1.15, 2 finalists": {"start_scales": (0.85, 1.15), "n_finalists": 2},
    "scales 1, 0.85, 1.15": {"start_scales": (1.0, 0.85, 1.15), "n_finalists": 1},
    "scales 1, 0.85, 1.15, 2 finalists": {"start_scales": (1.0, 0.85, 1.15), "n_finalists": 2},
    "default": {},                      # the library's (aam.fitting.fitter.BOX_START_SCALES), the model's prior weight
}
# the shape prior's weight (a factor on the noise variance; "default" is the bundled model's, which the folds carry)
VARIANTS.update({f"prior weight {w:g}": {"prior_weight": w} for w in (1.0, 4.0, 8.0, 12.0, 16.0, 24.0)})



def folds():
    """name -> (training images, training shapes, held-out Dataset)."""
    lfpw = aam.load_dataset(SHARED / "lfpw" / "trainset")
    helen = aam.load_dataset(SHARED / "helen" / "trainset")
    out = {}
    for name, data, other, r in (("1", helen, lfpw, 4), ("2", helen, lfpw, 0), ("3", lfpw, helen, 2)):
        held = [i for i in range(len(data)) if i % 5 == r]
        kept = [i for i in range(len(data)) if i % 5 != r]
        out[name] = (other.images + [data.images[i] for i in kept], other.shapes + [data.shapes[i] for i in kept],
                     data.subset(held))
    return out


def fold_model(name, images, shapes, cache):
    path = Path(cache) / f"fold{name}_mirror.npz"
    if path.exists():
        model = aam.load_model(path)
        model.meta["fit_defaults"] = aam.load_model("face68").meta["fit_defaults"]     # as the bundled model
        return model
    flipped = list(mirrored(images, shapes))
    t0 = time.perf_counter()
    model = aam.AAM.train(images + [im for im, _ in flipped], shapes + [s for _, s in flipped],
                          contours=aam.landmarks.IBUG68_CONTOURS, max_texture_modes=150)
    model.meta["fit_defaults"] = aam.load_model("face68").meta["fit_defaults"]
    print(f"fold {name}: trained in {time.perf_counter() - t0:.0f} s: {model}", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return model


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", required=True, help="folder for the folds' models (reused when there)")
    parser.add_argument("--folds", default="1,2,3")
    parser.add_argument("--variants", default=";".join(VARIANTS), help="semicolon-separated names of VARIANTS")
    parser.add_argument("--method", default="aic")
    args = parser.parse_args()
    names = args.variants.split(";")
    all_folds = folds()
    print("| fold | variant | mean | median | fail (>0.05) | median fit |")
    print("| --- | --- | --- | --- | --- | --- |")
    for fold in args.folds.split(","):
        images, shapes, held = all_folds[fold]
        model = fold_model(fold, images, shapes, args.cache)
        rng = np.random.default_rng(1)
        boxes = [perturbed_box(s, rng) for s in held.shapes]
        errors = {n: [] for n in names}
        times = {n: [] for n in names}
        model.fit(held.images[0], box=boxes[0], method=args.method, keep_history=False)     # warm-up
        for i, (image, box, truth) in enumerate(zip(held.images, boxes, held.shapes)):
            for n in (names if i % 2 == 0 else names[::-1]):
                r = model.fit(image, box=box, method=args.method, keep_history=False, **VARIANTS[n])
                errors[n].append(normalised_error(r.points, truth))
                times[n].append(r.time_ms)
        for n in names:
            s = summarise_errors(errors[n])
            print(f"| {fold} ({len(held)}) | {n} | {s['mean']:.4f} | {s['median']:.4f} | {s['failure_rate']:.3f} | "
                  f"{np.median(times[n]):.1f} ms |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
