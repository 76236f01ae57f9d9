"""Shared pieces of the benchmark scripts: data paths, the IMM split, timing rows."""

import json
import time
from pathlib import Path

import cv2
import numpy as np

import aam
from aam.evaluation import bounding_box, interocular_error, normalised_error, summarise_errors

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def imm_split():
    """IMM train (persons 01-30) and test (31-40) datasets and the shared perturbed boxes."""
    data = aam.load_dataset(SHARED / "imm_face_db")
    train = data.subset(lambda name: int(name[:2]) <= 30)
    test = data.subset(lambda name: int(name[:2]) > 30)
    boxes = aam.evaluation.read_boxes(SHARED / "boxes" / "imm_test_perturbed.json")
    return train, test, [boxes[n] for n in test.names]


def lfpw_split():
    train = aam.load_dataset(SHARED / "lfpw" / "trainset")
    test = aam.load_dataset(SHARED / "lfpw" / "testset")
    boxes = aam.evaluation.read_boxes(SHARED / "boxes" / "lfpw_test_perturbed.json")
    return train, test, [boxes[n] for n in test.names]


#: What a fit is handed: the image converted to float32 gray beforehand (the
#: default, as the peers are timed), or as OpenCV gives it (``cv2.imread``
#: colour, or ``cv2.IMREAD_GRAYSCALE``), converted inside the fit.
INPUTS = {
    "float32 gray": aam.validation.as_gray,
    "uint8 BGR": lambda image: image,
    "uint8 gray": lambda image: cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image,
}


def evaluate(model, test, boxes, inputs="float32 gray", **options):
    """Fit every test image from its box (after one warm-up fit); a summary row.

    `inputs` is a key of :data:`INPUTS`: what the fit is handed (the dataset's images are uint8 BGR).
    """
    grays = [INPUTS[inputs](im) for im in test.images]
    model.fit(grays[0], box=boxes[0], keep_history=False, **options)
    errors, times, interocular = [], [], []
    for g, box, truth in zip(grays, boxes, test.shapes):
        t0 = time.perf_counter()
        result = model.fit(g, box=box, keep_history=False, **options)
        times.append(1e3 * (time.perf_counter() - t0))
        errors.append(normalised_error(result.points, truth))
        if len(truth) == 68:
            interocular.append(interocular_error(result.points, truth))
    row = summarise_errors(errors)
    if interocular:
        row["interocular_mean"] = float(np.mean(interocular))
    row["median_ms"] = float(np.median(times))
    row["fits_per_s"] = 1e3 / row["median_ms"]
    row["errors"] = [float(e) for e in errors]
    return row


def no_fitting(model, test, boxes):
    errors = [normalised_error(model.shape_from_box(b), t) for b, t in zip(boxes, test.shapes)]
    row = summarise_errors(errors)
    row["errors"] = errors
    return row


def gt_boxes(test):
    return [bounding_box(s) for s in test.shapes]


def table(rows, title):
    io = any("interocular_mean" in r for r in rows.values())
    lines = [f"\n{title}\n", "| fitter | mean | median | fail (>0.05) | median fit | fits/s |"
             + (" inter-ocular mean |" if io else ""), "| --- | --- | --- | --- | --- | --- |" + (" --- |" if io else "")]
    for name, r in rows.items():
        ms = f"{r['median_ms']:.2f} ms" if "median_ms" in r else "-"
        fps = f"{r['fits_per_s']:.0f}" if "fits_per_s" in r else "-"
        extra = (f" {r['interocular_mean']:.4f} |" if "interocular_mean" in r else " - |") if io else ""
        lines.append(f"| {name} | {r['mean']:.4f} | {r['median']:.4f} | {r['failure_rate']:.2f} | {ms} | {fps} |"
                     + extra)
    return "\n".join(lines)


def dump(path, payload):
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(payload, f, indent=1)
