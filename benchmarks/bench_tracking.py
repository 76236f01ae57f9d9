"""Tracking benchmark: a synthetic video with exact ground truth and the FGNet talking-face video.

(a) synthetic: a 300-frame talking, moving face (a jump at frame 150, no face
    on frames 220-229), a model trained on synthetic faces of the same size:
    mean error, drift (last 50 face frames minus the first 50), re-acquisition
    delay after the jump and the gap, lost frames.
(b) ../shared/data/video/franck.mp4 (4,800 frames, 360x288) with a model
    (an AAM, or for the "asm" row an ASM) trained on the LFPW training set and thresholds calibrated on the LFPW
    test set: frames per second end to end (decoding, tracking, CSV) and in
    the tracker only, fraction of frames lost, and jitter -- the mean
    frame-to-frame landmark motion left after removing the best similarity
    between the two frames (the face's own motion), over the face size.
    A few overlay frames are saved as PNG under --out.

Run on one core (the default sets the BLAS and OpenCV thread counts to 1):

    python benchmarks/bench_tracking.py [--out /tmp/aam_track] [--model lfpw.npz] [--frames N]
"""

import argparse
import os
import sys

if "--threads-any" not in sys.argv:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import aam  # noqa: E402
from aam.evaluation import face_size, normalised_error  # noqa: E402
from aam.synthetic import make_dataset, make_video  # noqa: E402
from aam.tracking import Tracker, calibrate_tracking, draw_track, residual_motion, track_video  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

CONFIGS = {
    "poic (default)": dict(method="poic"),
    "poic + one_euro": dict(method="poic", smoothing="one_euro"),
    "aic": dict(method="aic"),
    "poic, both levels": dict(method="poic", levels=(0, 1)),
    "asm": dict(model="asm"),              # an Active Shape Model trained on the same images
}


def _tracker(models, options, **extra):
    """A Tracker for one config: `models` maps "aam" / "asm" to the trained models."""
    options = dict(options)
    model = models[options.pop("model", "aam")]
    return model, Tracker(model, **extra, **options)


def jitter(points_list):
    """Mean similarity-free frame-to-frame motion over consecutive tracked frames: (pixels, / face size)."""
    px, rel = [], []
    for a, b in zip(points_list[:-1], points_list[1:]):
        if a is None or b is None:
            continue
        m = residual_motion(a, b)
        px.append(m)
        rel.append(m / face_size(b))
    return (float(np.mean(px)), float(np.mean(rel))) if px else (float("nan"), float("nan"))


def synthetic(seed=0):
    size = (320, 240)
    video = make_video(300, seed=seed, image_size=size)
    images, shapes = make_dataset(60, seed=1, image_size=size)
    t0 = time.perf_counter()
    models = {"aam": aam.AAM.train(images, shapes, detector=True)}
    train_s = time.perf_counter() - t0
    models["asm"] = aam.ASM.train(images, shapes)
    held_out = make_dataset(40, seed=7, image_size=size)
    rows = {}
    (jump,), ((_, gap_end),) = video.jump_at, video.no_face
    for name, options in CONFIGS.items():
        model, tracker = _tracker(models, options)
        if tracker.thresholds["source"] != "calibrated":
            calibrate_tracking(model, *held_out, tracker=tracker)
        tracker.reset()
        tracker.update(video.frames[0])          # warm-up (precomputation of the fitting data)
        tracker.reset()
        results = [tracker.update(f) for f in video.frames]
        errors = np.array([normalised_error(r.points, video.points[i])
                           if r.points is not None and video.face_present[i] else np.nan
                           for i, r in enumerate(results)])
        face = np.flatnonzero(video.face_present)
        tracked = np.isfinite(errors)

        def delay(event):
            for i in range(event, len(results)):
                if results[i].points is not None and errors[i] < 0.03:
                    return i - event
            return None

        ms = np.array([r.time_ms for r in results])
        steady = [r.time_ms for r in results if r.state == "tracking"]
        rows[name] = {
            "mean_error": float(np.nanmean(errors)),
            "max_error": float(np.nanmax(errors)),
            "drift": float(np.nanmean(errors[face[-50:]]) - np.nanmean(errors[face[:50]])),
            "reacquire_delay_jump": delay(jump),
            "reacquire_delay_gap": delay(gap_end),
            "lost_on_face_frames": int(np.sum(video.face_present & ~tracked)),
            "lost_on_no_face_frames": int(np.sum(~video.face_present & ~tracked)),
            "no_face_frames": int(np.sum(~video.face_present)),
            "fps_tracking_all": float(len(ms) / (ms.sum() / 1e3)),
            "fps_tracking_steady": float(1e3 / np.median(steady)),
            "jitter_px": jitter([r.points for r in results])[0],
            "true_jitter_px": jitter(list(video.points[video.face_present]))[0],
        }
    return {"train_seconds": train_s, "rows": rows}


def lfpw_model(path):
    if path and os.path.exists(path):
        return aam.load_model(path), 0.0
    train = aam.load_dataset(SHARED / "lfpw" / "trainset")
    t0 = time.perf_counter()
    model = aam.AAM.train(train.images, train.shapes, contours=train.contours, detector=True)
    seconds = time.perf_counter() - t0
    if path:
        model.save(path)
    return model, seconds


def franck(models, out, n_frames=None, configs=None):
    video = SHARED / "video" / "franck.mp4"
    if not video.exists():
        print(f"skipping the real video: {video} not found")
        return None
    test = aam.load_dataset(SHARED / "lfpw" / "testset")
    rows = {}
    keep = {0, 1000, 2000, 3000, 4000, 4799}
    for name in configs or CONFIGS:
        model, tracker = _tracker(models, CONFIGS[name], fps=24.0)
        if tracker.thresholds["source"] != "calibrated":
            calibrate_tracking(model, test.images, test.shapes, tracker=tracker)
        tracker.reset()
        points, states, fit_ms, update_ms, lost_frames, quality = [], [], [], [], [], []
        saved = []
        tag = "".join(ch if ch.isalnum() else "_" for ch in name.replace(" (default)", "")).strip("_")

        def on_frame(frame, result):
            points.append(result.points)
            states.append(result.state)
            update_ms.append(result.time_ms)
            fit_ms.append(result.fit_ms)
            quality.append(result.quality)
            i = result.frame_index
            if result.state == "lost":
                lost_frames.append(i)
            if i in keep or (result.state == "lost" and len(lost_frames) <= 3):
                p = Path(out) / f"franck_{tag}_{i:05d}_{result.state}.png"
                cv2.imwrite(str(p), draw_track(frame, result, model.contours))
                saved.append(str(p))

        summary = track_video(model, video, out_csv=Path(out) / f"franck_{tag}.csv", tracker=tracker,
                              progress=False, max_frames=n_frames, on_frame=on_frame)
        steady = [u for u, s in zip(update_ms, states) if s == "tracking"]
        jit_px, jit_rel = jitter(points)
        rows[name] = {
            "frames": summary["frames"],
            "lost": summary["lost"],
            "lost_fraction": summary["lost_fraction"],
            "reacquired": summary["reacquired"],
            "fps_end_to_end": summary["fps"],
            "fps_tracker": summary["fps_tracking"],
            "fps_fitting_steady": float(1e3 / np.median(steady)) if steady else float("nan"),
            "median_update_ms": summary["median_update_ms"],
            "jitter_px": jit_px,
            "jitter_rel": jit_rel,
            "median_quality": float(np.nanmedian(quality)) if np.isfinite(quality).any() else float("nan"),
            "first_lost_frames": lost_frames[:20],
            "thresholds": summary["thresholds"],
            "overlays": saved,
        }
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="/tmp/aam_track")
    parser.add_argument("--model", default=None, help="LFPW model file: loaded if it exists, else written")
    parser.add_argument("--frames", type=int, default=None, help="at most this many frames of the real video")
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--threads-any", action="store_true", help="do not pin BLAS / OpenCV to one thread")
    parser.add_argument("--configs", nargs="*", default=None, choices=list(CONFIGS))
    args = parser.parse_args(argv)
    if not args.threads_any:
        cv2.setNumThreads(1)
    os.makedirs(args.out, exist_ok=True)
    report = {}
    if not args.skip_synthetic:
        report["synthetic"] = synthetic()
        print("\n(a) synthetic video, 300 frames 320x240 (jump at 150, no face 220-229)\n")
        print("| config | mean err | max err | drift | re-acq. delay jump / gap | lost on face | lost on no-face "
              "| fps (steady) | jitter px (true) |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for name, r in report["synthetic"]["rows"].items():
            print(f"| {name} | {r['mean_error']:.4f} | {r['max_error']:.4f} | {r['drift']:+.4f} | "
                  f"{r['reacquire_delay_jump']} / {r['reacquire_delay_gap']} | {r['lost_on_face_frames']} | "
                  f"{r['lost_on_no_face_frames']}/{r['no_face_frames']} | {r['fps_tracking_steady']:.0f} | "
                  f"{r['jitter_px']:.3f} ({r['true_jitter_px']:.3f}) |")
    model, train_s = lfpw_model(args.model)
    lfpw = aam.load_dataset(SHARED / "lfpw" / "trainset")
    models = {"aam": model, "asm": aam.ASM.train(lfpw.images, lfpw.shapes, contours=lfpw.contours)}
    rows = franck(models, args.out, args.frames, args.configs)
    if rows is not None:
        report["franck"] = {"train_seconds": train_s, "rows": rows}
        print(f"\n(b) franck.mp4, LFPW model (trained in {train_s:.0f} s)\n")
        print("| config | frames | lost | re-acq. | fps end to end | fps tracker | fps steady fit | median ms "
              "| jitter px | jitter / face |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for name, r in rows.items():
            print(f"| {name} | {r['frames']} | {r['lost']} ({100 * r['lost_fraction']:.2f} %) | {r['reacquired']} | "
                  f"{r['fps_end_to_end']:.0f} | {r['fps_tracker']:.0f} | {r['fps_fitting_steady']:.0f} | "
                  f"{r['median_update_ms']:.2f} | {r['jitter_px']:.3f} | {r['jitter_rel']:.4f} |")
            if r["first_lost_frames"]:
                print(f"  lost frames (first 20): {r['first_lost_frames']}")
        print(f"\noverlays in {args.out}")
    with open(Path(args.out) / "bench_tracking.json", "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1, default=float)
    return report


if __name__ == "__main__":
    main()
