"""Choosing the bundled face model's options on held-out training faces, never on the LFPW test set.

Run: ``python benchmarks/cv_face68.py [--configs "base;50 appearance;..."] [--json out.json]``

Train on LFPW ``trainset`` + four fifths of HELEN ``trainset`` (every fifth
HELEN face held out, 174 faces), fit the held-out faces from perturbed boxes
drawn as the evaluation protocol draws them (log-normal scale sigma 0.1,
shift sigma 0.05 of the box, seed 1) and compare the configurations' mean
errors. The configurations differ in training options (shape variance, frame size,
mirroring) and fitting options (appearance modes). Texture modes kept beyond
those fitted change nothing a fit does (measured: 250 instead of 150 gave the
same errors to the last digit), only the file's size.
"""

import argparse
import json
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

#: name -> (training options, mirror, fitting options)
CONFIGS = {
    "base": ({}, False, {}),
    "50 appearance": ({}, False, {"n_appearance": [5, 50]}),
    "80 appearance": ({}, False, {"n_appearance": [5, 80]}),
    "20 shape": ({}, False, {"n_shape": [3, 20]}),
    "25 shape": ({}, False, {"n_shape": [3, 25]}),
    "20 shape, 50 appearance": ({}, False, {"n_shape": [3, 20], "n_appearance": [5, 50]}),
    "25 shape, 80 appearance": ({}, False, {"n_shape": [3, 25], "n_appearance": [5, 80]}),
    "mirror": ({}, True, {}),
    "mirror, 50 appearance": ({}, True, {"n_appearance": [5, 50]}),
    "mirror, 80 appearance": ({}, True, {"n_appearance": [5, 80]}),
    "mirror, 20 shape, 50 appearance": ({}, True, {"n_shape": [3, 20], "n_appearance": [5, 50]}),
    "mirror, 25 shape, 80 appearance": ({}, True, {"n_shape": [3, 25], "n_appearance": [5, 80]}),
    "mirror, 50 appearance, 9 starts": ({}, True, {"n_appearance": [5, 50], "n_starts": 9}),
    "mirror, 50 appearance, 7 starts": ({}, True, {"n_appearance": [5, 50], "n_starts": 7}),
    "mirror, 50 appearance, 11 starts": ({}, True, {"n_appearance": [5, 50], "n_starts": 11}),
    "mirror, 9 starts": ({}, True, {"n_starts": 9}),
    "9 starts, 50 appearance": ({}, False, {"n_appearance": [5, 50], "n_starts": 9}),
    "mirror, 50 appearance, 15 starts": ({}, True, {"n_appearance": [5, 50], "n_starts": 15}),
    "mirror, 50 appearance, 60 iterations": ({}, True, {"n_appearance": [5, 50], "criteria": (3, 60, 0.1)}),
    "mirror, 10/50 appearance": ({}, True, {"n_appearance": [10, 50]}),
    "mirror, 3/50 appearance": ({}, True, {"n_appearance": [3, 50]}),
    "shape 0.99": ({"shape_variance": 0.99}, False, {}),
    "frame 4000": ({"frame_pixels": 4000}, False, {}),
}


def split():
    lfpw = aam.load_dataset(SHARED / "lfpw" / "trainset")
    helen = aam.load_dataset(SHARED / "helen" / "trainset")
    held = [i for i in range(len(helen)) if i % 5 == 4]
    kept = [i for i in range(len(helen)) if i % 5 != 4]
    train = (lfpw.images + [helen.images[i] for i in kept], lfpw.shapes + [helen.shapes[i] for i in kept])
    return train, helen.subset(held)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", default=";".join(CONFIGS), help="semicolon-separated names of CONFIGS")
    parser.add_argument("--methods", default="aic,poic")
    parser.add_argument("--json")
    parser.add_argument("--cache", help="folder to keep the trained models in (reused when they are there)")
    args = parser.parse_args()
    (images, shapes), held = split()
    rng = np.random.default_rng(1)
    boxes = [perturbed_box(s, rng) for s in held.shapes]
    print(f"training on {len(images)} faces, validating on {len(held)} held-out HELEN faces")
    models, rows = {}, {}
    for name in args.configs.split(";"):
        train_options, mirror, fit_options = CONFIGS[name]
        key = (json.dumps(train_options, sort_keys=True), mirror)
        cached = None
        if args.cache:
            tag = "_".join(f"{k}{v}" for k, v in sorted(train_options.items())) + ("_mirror" if mirror else "")
            cached = Path(args.cache) / f"cv_{tag or 'base'}.npz"
            if key not in models and cached.exists():
                models[key] = aam.load_model(cached)
        if key not in models:
            t0 = time.perf_counter()
            ims, shs = images, shapes
            if mirror:
                flipped = list(mirrored(images, shapes))
                ims, shs = images + [im for im, _ in flipped], shapes + [s for _, s in flipped]
            models[key] = aam.AAM.train(ims, shs, contours=aam.landmarks.IBUG68_CONTOURS, **train_options)
            print(f"{name}: trained in {time.perf_counter() - t0:.0f} s: {models[key]}")
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                models[key].save(cached)
        model = models[key]
        for method in args.methods.split(","):
            errors = [normalised_error(model.fit(im, box=b, method=method, keep_history=False, **fit_options).points,
                                       truth) for im, b, truth in zip(held.images, boxes, held.shapes)]
            rows[f"{name}, {method}"] = summarise_errors(errors)
            r = rows[f"{name}, {method}"]
            print(f"| {name} | {method} | {r['mean']:.4f} | {r['median']:.4f} | {r['failure_rate']:.3f} |", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
