"""Tracking that knows when it is wrong (issue 19): today's tracker against the recovering one, poic and aic.

(a) ../shared/data/video/franck.mp4 (4,800 frames) with the bundled face68 model, a copy calibrated in
    /tmp on its training faces (LFPW trainset + HELEN trainset, tools/models/calibrate_face68.py; never on
    LFPW testset or the video), against dlib's track franck_dlib68.npz (a reference, not ground truth):
    median / 95th percentile / max error in face sizes, frames above 0.08 reported as "tracking", frames
    per state, end-to-end frames/s (decoding, tracking, CSV; each configuration's runs alternate in one
    process and the best of --repeats is kept; by wall clock and by the process's CPU time, which a
    machine shared with other jobs disturbs less), and how well the quality predicts the error: Spearman's
    rank correlation and the share of frames above 0.05 / 0.08 caught at a 2 % / 5 % false-alarm rate
    (the quality threshold below which that share of frames under 0.04 falls).
(b) synthetic videos with exact landmarks (aam.synthetic.make_video): head turns, an occluding hand,
    fast sideways sweeps, cuts (jumps) with a run of frames without a face; a model trained and calibrated
    on synthetic stills. Error bounds (median / p95 / max on frames with points), precision / recall of
    "not tracking" against the truth (bad frame: no face, or error above 0.08), the recovery delay after
    each event, and the per-point confidence of occluded against visible points.
(c) the One-Euro smoother's lag on fast motion: the exact landmarks of a fast sweep, with 0.5 px of
    jitter, through LandmarkSmoother; lag = the smoothed centroid's offset along the motion over the
    speed (frames), and the jitter left on still frames, for the defaults and alternatives.

"Today's tracker" is aam/tracking/tracker.py as of the merge base with main, loaded from git beside the
new one.

    python benchmarks/tracking_recovery.py [--frames N] [--repeats 1] [--skip-synthetic] [--skip-franck]
        [--recalibrate]
"""

import argparse
import importlib.util
import os
import subprocess
import sys

if "--threads-any" not in sys.argv:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

import aam  # noqa: E402
from aam.evaluation import bounding_box, normalised_error  # noqa: E402
from aam.synthetic import make_dataset, make_video  # noqa: E402
from aam.tracking import LandmarkSmoother, Tracker, calibrate_tracking, track_video  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT / "tools" / "models"))
from calibrate_face68 import calibrate_face68, training_faces  # noqa: E402

BAD = 0.08


def tracker_before():
    """The Tracker class of aam/tracking/tracker.py at the merge base with main (today's tracker)."""
    base = subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], capture_output=True, text=True,
                          check=True).stdout.strip()
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{base}:aam/tracking/tracker.py"],
                            capture_output=True, text=True, check=True).stdout
    path = Path("/tmp") / f"aam_tracker_before_{base[:10]}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("aam.tracking.tracker_before", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.Tracker, base[:10]


def caught(quality, error, bad, good=0.04, rates=(0.02, 0.05)):
    """Share of frames with error > `bad` whose quality is below the level that `rate` of frames with
    error < `good` fall below, for each rate."""
    q, e = np.asarray(quality, float), np.asarray(error, float)
    ok = np.isfinite(q) & np.isfinite(e)
    q, e = q[ok], e[ok]
    g, b = q[e < good], q[e > bad]
    if not len(g) or not len(b):
        return [float("nan")] * len(rates)
    return [float(np.mean(b < np.percentile(g, 100 * r))) for r in rates]


def summarise(points, states, quality, reference, found, fps):
    err = np.array([normalised_error(p, reference[i]) if p is not None and found[i] else np.nan
                    for i, p in enumerate(points)])
    states = np.array(states)
    q = np.array(quality, dtype=float)
    ok = np.isfinite(err) & np.isfinite(q)
    return {
        "median": float(np.nanmedian(err)), "p95": float(np.nanpercentile(err, 95)), "max": float(np.nanmax(err)),
        "above_006": int(np.nansum(err > 0.06)),
        "above_008": int(np.nansum(err > BAD)),
        "above_008_tracking": int(np.sum((err > BAD) & (states == "tracking"))),
        "states": {s: int(np.sum(states == s)) for s in sorted(set(states.tolist()))},
        "fps": fps,
        "spearman": float(spearmanr(q[ok], err[ok])[0]) if ok.sum() > 2 else float("nan"),
        "caught_005": caught(q, err, 0.05), "caught_008": caught(q, err, BAD),
    }


def franck(repeats, n_frames, recalibrate=False):
    video = SHARED / "video" / "franck.mp4"
    ref = np.load(SHARED / "video" / "franck_dlib68.npz")
    reference, found = ref["points"].astype(np.float64), ref["found"]
    path = Path("/tmp/aam_face68_calibrated.npz")
    if recalibrate or not path.exists():
        t0 = time.perf_counter()
        model = aam.load_model("face68")
        images, shapes = training_faces()
        entries = calibrate_face68(model, images, shapes)
        model.save(path)
        print(f"face68 copy calibrated on its training faces in {time.perf_counter() - t0:.0f} s -> {path}")
    model = aam.load_model(path)
    for e in model.meta["tracking"]["calibrations"]:
        print(f"  {e['config']['method']}: doubt below quality {e['quality_doubt']:.3f}; on the calibration fits "
              f"it catches {100 * e['bad_caught']:.0f} % of the wrong ones at {100 * e['false_alarm']:.0f} % "
              f"false alarms, spearman(quality, error) {e['quality_error_spearman']:.2f}")
    before, base = tracker_before()
    configs = {f"today ({base}), poic": (before, dict(method="poic")),
               "recovering, poic": (Tracker, dict(method="poic")),
               f"today ({base}), aic": (before, dict(method="aic")),
               "recovering, aic": (Tracker, dict(method="aic"))}
    rows, runs = {}, {name: [] for name in configs}
    start_box = bounding_box(reference[0])
    cap = cv2.VideoCapture(str(video))
    first = cap.read()[1]
    cap.release()
    for rep in range(repeats):
        for name, (cls, options) in configs.items():
            tracker = cls(model, fps=24.0, **options)
            tracker.start(first, box=start_box)           # warm-up of the fitters
            points, states, quality, recovered = [], [], [], []

            def on_frame(frame, r):
                points.append(r.points)
                states.append(r.state)
                quality.append(r.quality)
                recovered.append(getattr(r, "recovered", ""))

            cpu = time.process_time()
            summary = track_video(model, video, out_csv=f"/tmp/aam_recovery_{rep}.csv", tracker=tracker,
                                  box=start_box, progress=False, max_frames=n_frames, on_frame=on_frame)
            cpu = time.process_time() - cpu
            runs[name].append((summary["fps"], summary["frames"] / cpu))
            if rep == 0:
                rows[name] = summarise(points, states, quality, reference, found, summary["fps"])
                rows[name]["recovered"] = {k: recovered.count(k) for k in ("previous", "refine", "search", "detection")}
    for name in configs:
        rows[name]["fps"] = max(f for f, _ in runs[name])
        rows[name]["fps_cpu"] = max(c for _, c in runs[name])
    return rows


def synthetic_model(size):
    images, shapes = make_dataset(60, seed=1, image_size=size)
    model = aam.AAM.train(images, shapes, detector=True)
    for method in ("poic", "aic"):
        calibrate_tracking(model, images, shapes, tracker=Tracker(model, method=method, detector=lambda f: []))
    return model


#: The synthetic videos: name -> make_video options (300 frames, 320 x 240).
VIDEOS = {
    "head turns (yaw 30)": dict(head_turn=30.0, jump_at=(), no_face=()),
    "occluding hand": dict(occlusion=((60, 100), (180, 220)), jump_at=(), no_face=()),
    "fast sweeps": dict(fast_motion=((50, 62), (150, 158), (240, 250)), jump_at=(), no_face=()),
    "cuts + no face": dict(jump_at=(80, 190), no_face=((140, 150),)),
    "all together": dict(head_turn=25.0, occlusion=((60, 90),), fast_motion=((120, 130),), jump_at=(200,),
                         no_face=((250, 258),)),
}


def synthetic(size=(320, 240), n=300):
    model = synthetic_model(size)
    before, base = tracker_before()
    configs = {f"today ({base}), poic": (before, dict(method="poic")),
               "recovering, poic": (Tracker, dict(method="poic")),
               f"today ({base}), aic": (before, dict(method="aic")),
               "recovering, aic": (Tracker, dict(method="aic"))}
    out = {}
    for vname, options in VIDEOS.items():
        video = make_video(n, seed=5, image_size=size, **options)
        events = sorted(set(video.jump_at) | {b for a, b in video.no_face} | {b for a, b in video.occlusion}
                        | {b for a, b in video.fast_motion})
        for cname, (cls, topts) in configs.items():
            tracker = cls(model, **topts)
            tracker.update(video.frames[0])
            tracker.reset()
            t0 = time.perf_counter()
            results = [tracker.update(f) for f in video.frames]
            fps = len(results) / (time.perf_counter() - t0)
            err = np.array([normalised_error(r.points, video.points[i]) if r.points is not None
                            and video.face_present[i] else np.nan for i, r in enumerate(results)])
            flagged = np.array([r.state != "tracking" for r in results])
            q = np.array([r.quality for r in results], dtype=float)
            ok = np.isfinite(q) & np.isfinite(err)
            truth = ~video.face_present | (err > BAD)
            tp = int(np.sum(flagged & truth))
            delays = []
            for ev in events:
                d = next((i - ev for i in range(ev, n) if results[i].points is not None and err[i] < 0.03
                          and results[i].state == "tracking"), None)
                delays.append(d)
            row = {"median": float(np.nanmedian(err)), "p95": float(np.nanpercentile(err, 95)),
                   "max": float(np.nanmax(err)), "bad_frames": int(truth.sum()),
                   "precision": tp / max(int(flagged.sum()), 1), "recall": tp / max(int(truth.sum()), 1),
                   "bad_tracking": int(np.sum(truth & ~flagged)), "delays": delays, "fps": fps,
                   "spearman": float(spearmanr(q[ok], err[ok])[0]) if ok.sum() > 2 else float("nan"),
                   "caught_008": caught(q, err, BAD),
                   "states": {s: int(sum(r.state == s for r in results))
                              for s in ("tracking", "uncertain", "lost", "reacquired")}}
            if video.occluded.any() and hasattr(results[0], "confidence"):
                occ, vis = [], []
                for i, r in enumerate(results):
                    if r.points is not None and video.occluded[i].any() and r.confidence is not None:
                        occ += r.confidence[video.occluded[i]].tolist()
                        vis += r.confidence[~video.occluded[i]].tolist()
                row["confidence_occluded_visible"] = (float(np.mean(occ)) if occ else float("nan"),
                                                      float(np.mean(vis)) if vis else float("nan"))
            out.setdefault(vname, {})[cname] = row
    return out


#: One-Euro settings compared on fast motion: name -> LandmarkSmoother options.
SMOOTHERS = {
    "defaults": {},
    "pose_beta 0.3": dict(pose_beta=0.3),
    "pose_beta 3": dict(pose_beta=3.0),
    "pose_beta 10": dict(pose_beta=10.0),
    "pose_min_cutoff 2, pose_beta 3": dict(pose_min_cutoff=2.0, pose_beta=3.0),
}


def one_euro_lag(size=(320, 240), n=120, seed=5):
    video = make_video(n, seed=seed, image_size=size, fast_motion=((30, 42), (80, 86)), jump_at=(), no_face=())
    rng = np.random.default_rng(0)
    noisy = video.points + rng.normal(0.0, 0.5, video.points.shape)
    centre = video.points.mean(axis=1)
    speed = np.gradient(centre[:, 0])
    fast = np.abs(speed) > 4.0
    still = np.abs(speed) < 0.5
    rows = {}
    for name, opts in SMOOTHERS.items():
        smoother = LandmarkSmoother(freq=video.fps, **opts)
        out = np.stack([smoother(p) for p in noisy])
        offset = out.mean(axis=1)[:, 0] - centre[:, 0]
        lag = -offset[fast] / speed[fast]                   # frames behind (positive: lagging)
        err = np.linalg.norm(out - video.points, axis=2).mean(axis=1)
        step = np.linalg.norm(np.diff(out, axis=0) - np.diff(video.points, axis=0), axis=2).mean(axis=1)
        rows[name] = {"lag_frames": float(np.mean(lag)), "lag_px": float(np.mean(np.abs(offset[fast]))),
                      "error_fast_px": float(np.mean(err[fast])), "error_still_px": float(np.mean(err[still])),
                      "jitter_still_px": float(np.mean(step[still[1:]])), "peak_speed_px": float(np.abs(speed).max())}
    raw_step = np.linalg.norm(np.diff(noisy, axis=0) - np.diff(video.points, axis=0), axis=2).mean(axis=1)
    rows["(unsmoothed)"] = {"lag_frames": 0.0, "lag_px": 0.0,
                            "error_fast_px": float(np.linalg.norm(noisy - video.points, axis=2).mean(axis=1)[fast].mean()),
                            "error_still_px": float(np.linalg.norm(noisy - video.points, axis=2).mean(axis=1)[still].mean()),
                            "jitter_still_px": float(np.mean(raw_step[still[1:]])), "peak_speed_px": rows["defaults"]["peak_speed_px"]}
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=None, help="at most this many frames of franck.mp4")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each franck configuration (best fps kept)")
    parser.add_argument("--skip-franck", action="store_true")
    parser.add_argument("--recalibrate", action="store_true",
                        help="calibrate the face68 copy again (default: reuse /tmp/aam_face68_calibrated.npz)")
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--threads-any", action="store_true")
    parser.add_argument("--json", default="/tmp/aam_tracking_recovery.json")
    args = parser.parse_args(argv)
    if not args.threads_any:
        cv2.setNumThreads(1)
    report = {}
    if not args.skip_franck and (SHARED / "video" / "franck.mp4").exists():
        rows = report["franck"] = franck(args.repeats, args.frames, args.recalibrate)
        print("\n(a) franck.mp4 against dlib's track (face sizes)\n")
        print("| config | median | p95 | max | >0.06 | >0.08 | >0.08 as tracking | states | recovered "
              "| fps end to end (wall / CPU) | spearman(q, err) | >0.05 caught at 2% / 5% FA | >0.08 caught at 2% / 5% FA |")
        print("| --- " * 13 + "|")
        names = list(rows)
        for name, r in rows.items():
            print(f"| {name} | {r['median']:.4f} | {r['p95']:.4f} | {r['max']:.3f} | {r['above_006']} | "
                  f"{r['above_008']} | {r['above_008_tracking']} | {r['states']} | {r['recovered']} | "
                  f"{r['fps']:.0f} / {r['fps_cpu']:.0f} | {r['spearman']:.2f} | {r['caught_005'][0]:.2f} / {r['caught_005'][1]:.2f} | "
                  f"{r['caught_008'][0]:.2f} / {r['caught_008'][1]:.2f} |")
        for a, b in ((names[0], names[1]), (names[2], names[3])):
            print(f"fps ratio {b} / {a}: {rows[b]['fps'] / rows[a]['fps']:.2f} wall, "
                  f"{rows[b]['fps_cpu'] / rows[a]['fps_cpu']:.2f} CPU time")
    if not args.skip_synthetic:
        report["synthetic"] = syn = synthetic()
        print("\n(b) synthetic videos, 300 frames 320x240, exact landmarks (bad frame: no face or error > 0.08)\n")
        print("| video | config | median | p95 | max | bad frames | bad as tracking | precision | recall "
              "| states | delays after events | conf. occluded / visible | spearman(q, err) "
              "| >0.08 caught at 2% / 5% FA | fps |")
        print("| --- " * 15 + "|")
        for vname, rows in syn.items():
            for cname, r in rows.items():
                conf = r.get("confidence_occluded_visible")
                conf = f"{conf[0]:.2f} / {conf[1]:.2f}" if conf else ""
                print(f"| {vname} | {cname} | {r['median']:.4f} | {r['p95']:.4f} | {r['max']:.3f} | "
                      f"{r['bad_frames']} | {r['bad_tracking']} | {r['precision']:.2f} | {r['recall']:.2f} | "
                      f"{r['states']} | {r['delays']} | {conf} | {r['spearman']:.2f} | "
                      f"{r['caught_008'][0]:.2f} / {r['caught_008'][1]:.2f} | {r['fps']:.0f} |")
        report["one_euro"] = lag = one_euro_lag()
        print("\n(c) One-Euro smoothing of exact landmarks (+0.5 px noise) on fast sweeps\n")
        print("| smoother | lag (frames) | lag px | error fast px | error still px | jitter still px | peak speed px/frame |")
        print("| --- " * 7 + "|")
        for name, r in lag.items():
            print(f"| {name} | {r['lag_frames']:.2f} | {r['lag_px']:.2f} | {r['error_fast_px']:.2f} | "
                  f"{r['error_still_px']:.2f} | {r['jitter_still_px']:.3f} | {r['peak_speed_px']:.1f} |")
    with open(args.json, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1, default=float)
    return report


if __name__ == "__main__":
    main()
