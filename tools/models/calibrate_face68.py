"""Calibrate the tracker's thresholds of a 68-point face model on its training faces, and write them into the file.

Run: ``python tools/models/calibrate_face68.py MODEL.npz [--out OUT.npz] [--n-images 600] [--methods poic aic]``

The faces are 300-W LFPW ``trainset`` and HELEN ``trainset`` (the model's
training set, never LFPW ``testset`` nor a video): :func:`aam.calibrate_tracking`
fits each from its landmarks perturbed as between two frames, from starts
displaced by about 0.15 face sizes, and on the image rolled so the start
lies on background, and stores the loss and doubt thresholds and the
per-point confidence levels in ``model.meta["tracking"]`` for the default
tracker of each method. The model is written to `--out` (default: over
MODEL.npz, atomically) and the measured rates printed.
"""

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import aam  # noqa: E402
from aam.tracking import Tracker, calibrate_tracking  # noqa: E402

#: The training folders calibrated on (the model's training set).
TRAINING_FOLDERS = ("lfpw/trainset", "helen/trainset")


def training_faces():
    """Images and shapes of LFPW trainset + HELEN trainset (not mirrored)."""
    images, shapes = [], []
    for folder in TRAINING_FOLDERS:
        data = aam.load_dataset(SHARED / folder)
        images += list(data.images)
        shapes += list(data.shapes)
    return images, shapes


def calibrate_face68(model, images, shapes, *, methods=("poic", "aic"), n_images=600, seed=0):
    """Calibrate the default :class:`~aam.tracking.Tracker` of each of `methods` on the faces given
    (stored in ``model.meta["tracking"]``); returns ``{method: entry}``."""
    entries = {}
    for method in methods:
        tracker = Tracker(model, method=method, detector=lambda frame: [])
        entries[method] = calibrate_tracking(model, images, shapes, tracker=tracker, n_images=n_images, seed=seed)
    model.meta.setdefault("bundled", {})["tracking_calibrated_on"] = (
        f"{' + '.join(TRAINING_FOLDERS)} ({n_images} faces, evenly spread): the tracker's thresholds")
    return entries


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="the model file (.npz) to calibrate")
    parser.add_argument("--out", help="where to write the calibrated model (default: over MODEL)")
    parser.add_argument("--n-images", type=int, default=600)
    parser.add_argument("--methods", nargs="+", default=["poic", "aic"], choices=["poic", "aic", "sic"])
    args = parser.parse_args(argv)
    model = aam.load_model(args.model)
    t0 = time.perf_counter()
    images, shapes = training_faces()
    entries = calibrate_face68(model, images, shapes, methods=args.methods, n_images=args.n_images)
    for method, e in entries.items():
        print(f"{method}: residual {e['residual_typical']:.3f} typical / {e['residual']:.3f} lost, mahalanobis "
              f"{e['mahalanobis_typical']:.2f} / {e['mahalanobis']:.2f}, doubt below quality {e['quality_doubt']:.3f}"
              f" ({100 * e['false_alarm']:.0f} % of {e['n_good_fits']} good fits; catches "
              f"{100 * e['bad_caught']:.0f} % of {e['n_bad_fits']} wrong ones), spearman(quality, error) "
              f"{e['quality_error_spearman']:.2f}")
    out = args.out or args.model
    model.save(out)
    print(f"calibrated in {time.perf_counter() - t0:.0f} s; written to {out}")


if __name__ == "__main__":
    sys.exit(main())
