"""Build the bundled 68-point face model from the in-the-wild training faces in ../shared/data, and print its figures.

Run: ``python tools/models/build_face68.py [--out aam/models/face68.npz] [--no-mirror] [--max-texture-modes 150]
[--limit N] [--json figures.json]``

Training set: 300-W LFPW ``trainset`` (805) and HELEN ``trainset`` (870), 1,675
faces, and by default their mirror images (3,350); LFPW ``testset`` (224) stays
the test set. The model's metadata records what it was trained on, with which
options, the code version and the terms of the annotations. Figures: the
normalised error on the LFPW test set from the shared perturbed boxes
(DESIGN.md's protocol) for each fitter, the file size and the training time.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import aam  # noqa: E402
from aam.evaluation import interocular_error, normalised_error, read_boxes, summarise_errors  # noqa: E402
from aam.mirroring import mirrored  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calibrate_face68 import calibrate_face68  # noqa: E402

#: The terms under which the model may be used, recorded in its metadata (and the README).
TERMS = ("Trained from the iBUG 300-W annotations of LFPW and HELEN, which are provided for non-commercial "
         "research only (as dlib's 68-point model states); the images are web photographs. Use the model for "
         "non-commercial research.")


def code_version():
    """``git describe`` of this checkout, or the package version."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                             text=True, check=True).stdout.strip()
        return f"aam {aam.__version__} ({out})"
    except (OSError, subprocess.CalledProcessError):
        return f"aam {aam.__version__}"


def training_set(limit, mirror):
    """Images and shapes of LFPW trainset + HELEN trainset (the first `limit` of each), mirrored too."""
    images, shapes, sources = [], [], []
    for folder in ("lfpw/trainset", "helen/trainset"):
        data = aam.load_dataset(SHARED / folder)
        n = len(data) if limit is None else min(limit, len(data))
        images += data.images[:n]
        shapes += data.shapes[:n]
        sources.append({"folder": folder, "faces": n})
    if mirror:
        flipped = list(mirrored(images, shapes))
        images += [im for im, _ in flipped]
        shapes += [s for _, s in flipped]
    return images, shapes, sources


#: Fit defaults the model carries (``meta["fit_defaults"]``), chosen by benchmarks/cv_face68.py on
#: held-out HELEN training faces (every 5th): with mirroring, aic with 5 / 50 appearance modes
#: (coarsest / finer levels) 0.0327 against 0.0344 with the library's 5 / 30. More starts after
#: the regression (9 instead of 5: 0.0316) were not kept: within the noise of 174 faces, at twice
#: the time, and on the LFPW test set 0.0324 against 0.0316.
#: The shape prior's weight (``prior_weight``, a factor on the residual noise variance), 12 for every
#: method, chosen on three held-out folds of the training set (``benchmarks/cv_face68_search.py``'s,
#: each fold's model trained on the rest; mean error over the folds from perturbed boxes): aic 0.0314
#: with 1, 0.0301 with 4, 0.0300 with 8, 0.0296 with 12, 0.0299 with 16, 0.0300 with 24; sic 0.0333,
#: 0.0310 with 8, 0.0306 with 12; poic 0.0510, 0.0488 with 4, 0.0467 with 12.
FIT_DEFAULTS = {"appearance_modes": {"aic": [5, 50]}, "prior_weight": {"aic": 12.0, "sic": 12.0, "poic": 12.0}}


def evaluate(model, test, boxes, method):
    """Errors on `test` from `boxes` (None: from the detected face, without a box)."""
    errors, inter, times = [], [], []
    missed = 0
    model.fit(test.images[0], box=boxes[0] if boxes else None, method=method, keep_history=False)      # warm-up
    for i, (image, truth) in enumerate(zip(test.images, test.shapes)):
        t0 = time.perf_counter()
        try:
            result = model.fit(image, box=boxes[i] if boxes else None, method=method, keep_history=False)
        except aam.FitError:
            missed += 1
            continue
        times.append(1e3 * (time.perf_counter() - t0))
        errors.append(normalised_error(result.points, truth))
        inter.append(interocular_error(result.points, truth))
    row = summarise_errors(errors)
    row["no_face_detected"] = missed
    row["interocular_mean"] = float(np.mean(inter))
    row["median_ms"] = float(np.median(times))
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "aam" / "models" / "face68.npz"))
    parser.add_argument("--no-mirror", action="store_true", help="do not add the mirrored faces")
    parser.add_argument("--max-texture-modes", type=int, default=150)
    parser.add_argument("--limit", type=int, help="at most this many faces of each training folder (a quick try)")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()

    t0 = time.perf_counter()
    images, shapes, sources = training_set(args.limit, not args.no_mirror)
    parts = ", ".join(f"{s['folder']} {s['faces']}" for s in sources)
    print(f"{len(images)} training faces ({parts}{', and their mirror images' if not args.no_mirror else ''})")
    options = {"max_texture_modes": args.max_texture_modes, "contours": aam.landmarks.IBUG68_CONTOURS}
    model = aam.AAM.train(images, shapes, progress=True, **options)
    seconds = time.perf_counter() - t0
    model.meta["fit_defaults"] = FIT_DEFAULTS
    model.meta["bundled"] = {
        "name": "face68",
        "trained_on": sources,
        "mirrored": not args.no_mirror,
        "n_faces": len(images),
        "options": {"max_texture_modes": args.max_texture_modes, "features": model.features,
                    "scales": model.scales, "fit_defaults": FIT_DEFAULTS,
                    "detector": model.meta["box_init"]["detector_name"]},
        "code_version": code_version(),
        "terms": TERMS,
        "test_set": "lfpw/testset (224 faces), disjoint from the training set",
    }
    # the tracker's loss / doubt thresholds and per-point levels, on the training faces (never the test set)
    calibrate_face68(model, *training_set(None, False)[:2])
    test = aam.load_dataset(SHARED / "lfpw" / "testset")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    size_mb = os.path.getsize(args.out) / 2 ** 20
    print(f"trained in {seconds:.0f} s: {model}; {args.out}: {size_mb:.1f} MB")

    table = read_boxes(SHARED / "boxes" / "lfpw_test_perturbed.json")
    boxes = [table[n] for n in test.names]
    rows = {m: evaluate(model, test, boxes, m) for m in ("aic", "sic", "poic")}
    rows.update({f"{m}, detected face (no box)": evaluate(model, test, None, m) for m in ("aic", "poic")})
    print("\nLFPW testset, starts from the shared perturbed boxes (or the detector's box)\n")
    print("| fitter | mean | median | fail (>0.05) | inter-ocular mean | median fit | no face found |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for m, r in rows.items():
        print(f"| {m} | {r['mean']:.4f} | {r['median']:.4f} | {r['failure_rate']:.2f} | "
              f"{r['interocular_mean']:.4f} | {r['median_ms']:.2f} ms | {r['no_face_detected']} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"file_mb": size_mb, "training_seconds": seconds, "n_faces": len(images),
                       "mirrored": not args.no_mirror, "max_texture_modes": args.max_texture_modes,
                       "lfpw_test": rows}, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
