"""Paired A/B of this checkout's aam against an earlier commit, in one process.

Run: ``python benchmarks/ab_commits.py --base COMMIT [--data imm,lfpw] [--tracking] [--no-asm] [--json out.json]``

The earlier commit's ``aam/`` is extracted (``git archive``) into a temporary
folder as the package ``aam_base`` (the package imports itself only
relatively, so both load side by side). Then, on the same data and boxes:

- training: both train on the IMM training persons; the model files' arrays
  are compared (identical training gives identical files);
- fitting: every test image is fitted by both, alternately (base first on
  even images, new first on odd ones, so neither always runs warm), from the
  shared perturbed boxes, with each fitter; the table gives both mean errors,
  the largest per-image difference in error and in landmark position, the
  median fit times and the median of the per-image time ratios new / base;
- tracking (``--tracking``): both trackers, with the same LFPW model file and
  calibrated thresholds, follow ``franck.mp4`` frame by frame: state counts,
  the largest landmark difference, and the tracking speed ratio.

Wall-clock times on a shared machine drift by a third between runs; paired
in one run, their ratio is what to read.
"""

import argparse
import importlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

if "--threads-any" not in sys.argv:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import aam  # noqa: E402
from _common import ROOT, SHARED, imm_split, lfpw_split  # noqa: E402

FITTERS = {
    "aic": dict(method="aic"),
    "sic": dict(method="sic"),
    "poic": dict(method="poic"),
    "poic (no prior)": dict(method="poic", prior=False),
    "aic, 45-start search": dict(method="aic", regress=False),
    "poic, 45-start search": dict(method="poic", regress=False),
    "aic, the box's start only": dict(method="aic", regress=False, n_starts=1),
}


def load_base(commit):
    """The package ``aam_base``: `commit`'s aam/, extracted into a temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix="aam_ab_"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, "aam"], check=True,
                             capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder)
    (folder / "aam").rename(folder / "aam_base")
    sys.path.insert(0, str(folder))
    return importlib.import_module("aam_base")


def paired(base_fit, new_fit, images, boxes, truths, errors_of):
    """Fit every image with both, alternating which goes first; per-image errors, times, point differences."""
    base_fit(images[0], boxes[0])
    new_fit(images[0], boxes[0])                          # warm-up: compilation, caches
    rows = {"base_err": [], "new_err": [], "base_ms": [], "new_ms": [], "points": []}
    for i, (image, box, truth) in enumerate(zip(images, boxes, truths)):
        order = ((base_fit, "base"), (new_fit, "new")) if i % 2 == 0 else ((new_fit, "new"), (base_fit, "base"))
        results = {}
        for fit, name in order:
            t0 = time.perf_counter()
            results[name] = fit(image, box)
            rows[f"{name}_ms"].append(1e3 * (time.perf_counter() - t0))
        for name in ("base", "new"):
            rows[f"{name}_err"].append(errors_of(results[name].points, truth))
        rows["points"].append(float(np.abs(results["base"].points - results["new"].points).max()))
    return rows


def summary(rows):
    base, new = np.array(rows["base_err"]), np.array(rows["new_err"])
    ratio = np.array(rows["new_ms"]) / np.array(rows["base_ms"])
    return {"base_mean": float(base.mean()), "new_mean": float(new.mean()),
            "max_error_difference": float(np.abs(base - new).max()), "max_point_difference": max(rows["points"]),
            "base_median_ms": float(np.median(rows["base_ms"])), "new_median_ms": float(np.median(rows["new_ms"])),
            "median_time_ratio": float(np.median(ratio))}


def print_table(title, table):
    print(f"\n{title}\n")
    print("| fitter | base mean | new mean | max error diff | max point diff (px) | base fit | new fit | new / base |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, s in table.items():
        print(f"| {name} | {s['base_mean']:.4f} | {s['new_mean']:.4f} | {s['max_error_difference']:.1e} | "
              f"{s['max_point_difference']:.1e} | {s['base_median_ms']:.2f} ms | {s['new_median_ms']:.2f} ms | "
              f"{s['median_time_ratio']:.3f} |")


def compare_files(a, b):
    """Names of the arrays that differ between two model files."""
    with np.load(a, allow_pickle=False) as x, np.load(b, allow_pickle=False) as y:
        keys = sorted(set(x.files) | set(y.files))
        return [k for k in keys if k != "__meta__" and (k not in x.files or k not in y.files
                                                         or not np.array_equal(x[k], y[k]))]


def fitting(base, name, train, test, boxes, workdir, train_both, asm=True):
    out = {}
    files = {"new": workdir / f"{name}_new.npz", "base": workdir / f"{name}_base.npz"}
    t0 = time.perf_counter()
    # no detector relation: the fits start from boxes, and an older base may not read a newer detector's entry
    model = aam.AAM.train(train.images, train.shapes, contours=train.contours, detector=False)
    model.save(files["new"])
    print(f"{name}: new trained in {time.perf_counter() - t0:.0f} s")
    if train_both:
        t0 = time.perf_counter()
        base.AAM.train(train.images, train.shapes, contours=train.contours, detector=False).save(files["base"])
        print(f"{name}: base trained in {time.perf_counter() - t0:.0f} s")
        out["model_arrays_that_differ"] = compare_files(files["new"], files["base"])
        print(f"{name}: model file arrays that differ: {out['model_arrays_that_differ'] or 'none'}")
    new_model, base_model = aam.load_model(files["new"]), base.load_model(files["new"])
    grays = [aam.validation.as_gray(im) for im in test.images]
    table = {}
    for label, options in FITTERS.items():
        rows = paired(lambda im, box: base_model.fit(im, box=box, keep_history=False, **options),
                      lambda im, box: new_model.fit(im, box=box, keep_history=False, **options),
                      grays, boxes, test.shapes, aam.evaluation.normalised_error)
        table[label] = summary(rows)
    if asm:
        asm_new = aam.ASM.train(train.images, train.shapes, contours=train.contours)
        asm_new.save(workdir / f"{name}_asm.npz")
        asm_base = base.load_model(workdir / f"{name}_asm.npz")
        rows = paired(lambda im, box: asm_base.fit(im, box=box, keep_history=False),
                      lambda im, box: asm_new.fit(im, box=box, keep_history=False),
                      grays, boxes, test.shapes, aam.evaluation.normalised_error)
        table["asm"] = summary(rows)
    print_table(f"{name}: starts from the shared perturbed boxes", table)
    out["fitters"] = table
    return out


def tracking(base, workdir, model_path):
    video = SHARED / "video" / "franck.mp4"
    train, test, _ = lfpw_split()
    if model_path is None or not Path(model_path).exists():
        model_path = model_path or workdir / "lfpw.npz"
        model = aam.AAM.train(train.images, train.shapes, contours=train.contours)
        model.save(model_path)
    model = aam.load_model(model_path)
    aam.calibrate_tracking(model, test.images, test.shapes)
    model.save(workdir / "lfpw_calibrated.npz")
    models = {"new": aam.load_model(workdir / "lfpw_calibrated.npz"),
              "base": base.load_model(workdir / "lfpw_calibrated.npz")}
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    for warm in (aam.Tracker(models["new"]), base.Tracker(models["base"])):    # compile, fill caches
        for frame in frames[:3]:
            warm.update(frame)
    trackers = {"new": aam.Tracker(models["new"]), "base": base.Tracker(models["base"])}
    counts = {k: {} for k in trackers}
    busy = {k: 0.0 for k in trackers}
    tracks = {k: [] for k in trackers}
    differences = []
    for n, frame in enumerate(frames):
        out = {}
        for name in (("base", "new") if n % 2 == 0 else ("new", "base")):
            t0 = time.perf_counter()
            out[name] = trackers[name].update(frame)
            busy[name] += time.perf_counter() - t0
            counts[name][out[name].state] = counts[name].get(out[name].state, 0) + 1
            tracks[name].append(out[name].points)
        if out["base"].points is not None and out["new"].points is not None:
            differences.append(float(np.abs(out["base"].points - out["new"].points).max()))
        elif (out["base"].points is None) != (out["new"].points is None):
            differences.append(float("inf"))
    differences = np.array(differences)
    jitter = {k: float(np.mean([aam.tracking.residual_motion(a, b) / aam.evaluation.face_size(b)
                                for a, b in zip(v[:-1], v[1:]) if a is not None and b is not None]))
              for k, v in tracks.items()}
    n = len(frames)
    result = {"frames": n, "states": counts, "jitter": jitter, "fps": {k: n / v for k, v in busy.items()},
              "time_ratio": busy["new"] / busy["base"], "point_difference": {
                  "median": float(np.median(differences)), "p99": float(np.percentile(differences, 99)),
                  "max": float(differences.max()), "frames_over_1px": int(np.sum(differences > 1.0))}}
    d = result["point_difference"]
    print(f"\nfranck.mp4, {n} frames: states base {counts['base']}, new {counts['new']}; jitter (face sizes) "
          f"base {jitter['base']:.5f}, new {jitter['new']:.5f}; landmark difference median {d['median']:.1e} px, "
          f"99th percentile {d['p99']:.1e}, max {d['max']:.1f} ({d['frames_over_1px']} frames over 1 px); "
          f"tracking {result['fps']['base']:.0f} -> {result['fps']['new']:.0f} frames/s "
          f"(time new / base {result['time_ratio']:.3f})")
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the earlier commit (anything git rev-parse takes)")
    parser.add_argument("--data", default="imm", help="comma-separated: imm, lfpw")
    parser.add_argument("--tracking", action="store_true", help="also track franck.mp4 with both")
    parser.add_argument("--model", help="LFPW model file for --tracking: loaded if it exists, else written")
    parser.add_argument("--json")
    parser.add_argument("--threads-any", action="store_true", help="do not pin BLAS to one thread")
    parser.add_argument("--no-asm", action="store_true", help="leave the ASM row out")
    args = parser.parse_args()
    base = load_base(args.base)
    workdir = Path(tempfile.mkdtemp(prefix="aam_ab_models_"))
    print(f"base: {args.base} ({base.__file__}); new: {aam.__file__}")
    report = {"base": args.base}
    splits = {"imm": imm_split, "lfpw": lfpw_split}
    for name in filter(None, args.data.split(",")):
        train, test, boxes = splits[name]()
        report[name] = fitting(base, name, train, test, boxes, workdir, train_both=(name == "imm"),
                               asm=not args.no_asm)
    if args.tracking:
        report["tracking"] = tracking(base, workdir, args.model)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
