"""The ``aam`` command: train, info, synth, fit, eval, track, demo, figures, annotate, morph, edit, direction.

Every error a user can cause -- a bad file, a bad option, a model of the
wrong kind -- ends as one line on stderr and exit status 2, never a
traceback; ``aam fit`` on a folder reports each image that failed and goes
on (exit status 1 if any did).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from . import annotate_cli, batch, space_cli
from .drawing import draw_fit
from .errors import AAMError, ParameterError
from .errors import one_line as _one_line
from .evaluation import bounding_box, normalised_error, perturbed_box, read_boxes, summarise_errors
from .fitting.result import FitResult
from .landmarks import IMAGE_EXTENSIONS, Dataset, load_dataset, write_pts
from .landmarks.text import write_text_atomic
from .limits import MAX_FRAME_PIXELS, MAX_IMAGE_PIXELS, MAX_PRIOR_WEIGHT, MAX_STARTS
from .loading import load_model
from .model import AAM
from .outputs import output_file, output_folder
from .plots import check_plot_path, plot_ced
from .progress import progress
from .tracking import calibrate_tracking, track_video
from .tracking.calibration import calibration_picks
from .video import CODECS

if TYPE_CHECKING:
    from .asm import ASM

__all__ = ["main", "build_parser", "summary"]


def _integer(minimum: int, maximum: int | None = None):
    """An argparse type: an integer in ``minimum .. maximum`` (the message names the option)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            bounds = f"{minimum} .. {maximum}" if maximum is not None else f">= {minimum}"
            raise argparse.ArgumentTypeError(f"expected an integer {bounds}, got {value}")
        return value
    return parse


def _number(text, *, low=0.0, high=math.inf, low_open=False, what="a number >= 0"):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and (value > low if low_open else value >= low) and value <= high):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def _nonnegative(text):
    return _number(text)


def _prior_weight(text):
    return _number(text, high=MAX_PRIOR_WEIGHT, what=f"a weight in [0, {MAX_PRIOR_WEIGHT:g}]")


def _fraction(text):
    return _number(text, high=1.0, low_open=True, what="a fraction in (0, 1]")


def _size(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    if w * h > MAX_IMAGE_PIXELS:
        raise argparse.ArgumentTypeError(f"{text} is too large (at most {MAX_IMAGE_PIXELS} pixels)")
    return w, h


def _scales(text):
    try:
        scales = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) and 0 < v <= 1 for v in scales):
        raise argparse.ArgumentTypeError(f"expected resolutions in (0, 1], got {text!r}")
    return scales


def _box(text):
    try:
        box = tuple(float(v) for v in text.split(","))
    except ValueError:
        box = ()
    if len(box) != 4 or not all(math.isfinite(v) for v in box) or box[2] <= 0 or box[3] <= 0:
        raise argparse.ArgumentTypeError(f"expected x,y,w,h (finite, with positive w and h), got {text!r}")
    return box


@contextlib.contextmanager
def _writing(target: str | os.PathLike) -> Iterator[None]:
    """An OSError while writing `target` reported as one about `target`, not the temporary file an atomic
    writer was filling."""
    try:
        yield
    except OSError as exc:
        exc.filename, exc.filename2 = os.fspath(target), None
        raise


def cmd_train(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    output_file(args.out, name="--out")              # before training, not after it
    data = load_dataset(args.data_dir, read_images=False)       # read on each pass, never all held
    print(f"{len(data)} images with {data.shapes[0].shape[0]} landmarks from {args.data_dir}")
    if args.asm:
        from .asm import ASM           # (here: the ASM, the synthetic faces and the figures are imported by
                                       # the commands that use them: every other command starts 0.07 s sooner)
        model = ASM.train(data, shape_variance=args.shape_variance, jobs=1 if args.jobs is None else args.jobs)
    else:
        model = AAM.train(data, scales=args.scales, frame_pixels=args.frame_pixels,
                          shape_variance=args.shape_variance, texture_variance=args.texture_variance,
                          features=args.features, progress=not args.quiet, jobs=args.jobs)
    if args.tracking:              # only the images calibrate_tracking fits are read
        spread = data.subset(calibration_picks(len(data)))
        calibrate_tracking(model, spread.images, spread.shapes)   # thresholds go into model.meta
    with _writing(args.out):
        model.save(args.out)
    print(summary(model))
    print(f"trained in {time.perf_counter() - t0:.1f} s, saved to {args.out}")
    return 0


def summary(model: AAM | ASM) -> str:
    """A short human-readable account of a model."""
    sm = model.shape_model
    lines = [
        f"{model.kind}: {model.n_points} points" + (f", features {model.features!r}" if hasattr(model, "features")
                                                   else f", {model.n_levels} pyramid levels"),
        f"  shape model: {sm.n_modes} modes, {100 * sm.explained_variance_ratio.sum():.1f}% of the variance",
    ]
    for lv in getattr(model, "levels", []):
        w, h = lv.warp.frame_size
        t = lv.texture
        lines.append(f"  scale {lv.scale:g}: frame {w}x{h} ({lv.warp.n_pixels} pixels), texture {t.n_modes} modes "
                     f"({100 * t.explained_variance_ratio.sum():.1f}%), combined {lv.appearance.n_modes} modes")
    if hasattr(model, "start_regressor"):
        reg = model.start_regressor
        lines.append("  start regression: " + (f"{reg.n_stages} stages on the coarsest level, {reg.n_shape} shape modes"
                                              if reg is not None else "none (the 45-start search is used)"))
    for key, value in model.meta.items():
        if key == "box_init":
            value = ", ".join(f"{k} box" for k, v in value.items() if v is not None) or "none"
        elif key == "tracking":
            value = f"loss thresholds calibrated ({len(value.get('calibrations', []))} tracker setting(s))"
        elif isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, dict):
            value = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in value.items())
        lines.append(f"  {key.replace('_', ' ')}: {value}")
    return "\n".join(lines)


def cmd_info(args: argparse.Namespace) -> int:
    print(summary(load_model(args.model)))
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    output_folder(args.out, name="OUT")
    from .synthetic import write_dataset
    paths = write_dataset(args.out, args.n, seed=args.seed, image_size=args.size, progress=not args.quiet)
    print(f"wrote {len(paths)} synthetic faces to {args.out}")
    return 0


def _image_files(path):
    if os.path.isdir(path):
        names = sorted(n for n in os.listdir(path) if os.path.splitext(n)[1].lower() in IMAGE_EXTENSIONS
                       and not n.startswith("."))
        return [os.path.join(path, n) for n in names]
    return [path]


MODEL_HELP = "a model file (.npz), or a bundled model's name: face68 (68 iBUG points, in-the-wild faces)"


def _fit_options(args, model=None):
    """Fit keyword arguments from the command line; an ASM model file means method "asm"."""
    if getattr(model, "kind", None) == "ASM" or args.method == "asm":
        if getattr(model, "kind", "ASM") != "ASM":
            raise ParameterError(f"--method asm needs an ASM model file (train one with 'aam train --asm'), "
                                 f"got a {model.kind}")
        return {"method": "asm"}
    if getattr(model, "kind", "AAM") != "AAM":
        raise ParameterError(f"--method {args.method} needs an AAM model file, got a {model.kind}")
    opts = {"method": args.method, "prior": not args.no_prior}
    if args.starts is not None:
        opts["n_starts"] = args.starts
    if args.finalists is not None:
        opts["n_finalists"] = args.finalists
    if args.prior_weight is not None:
        opts["prior_weight"] = args.prior_weight
    return opts


@contextlib.contextmanager
def _batch_options(args) -> Iterator[dict]:
    """``jobs`` and ``client`` of aam.batch from --jobs and --scheduler (the client closed after)."""
    client = batch.connect(args.scheduler) if args.scheduler else None
    try:
        yield {"jobs": args.jobs, "client": client}
    finally:
        if client is not None:
            client.close()


def cmd_fit(args: argparse.Namespace) -> int:
    output_folder(args.out, name="--out")
    if not os.path.exists(args.image):
        raise AAMError(f"{args.image}: no such image file or folder")
    files = _image_files(args.image)
    if not files:
        raise AAMError(f"{args.image}: the folder holds no image files ({', '.join(IMAGE_EXTENSIONS)})")
    model = load_model(args.model)
    if args.box is not None:
        boxes = [[args.box]] * len(files)
    elif args.boxes:
        table = read_boxes(args.boxes)                 # an image without a box fails
        keys = [(os.path.basename(p), os.path.splitext(os.path.basename(p))[0]) for p in files]
        boxes = [[table[k] for k in pair if k in table][:1] for pair in keys]
    else:                                  # every face the model's detector finds, largest first
        boxes = None
    report = args.report or (os.path.join(args.out, "report.jsonl") if os.path.isdir(args.image) else None)
    failures = 0
    with _batch_options(args) as where:
        for o in batch.fit_images(model, files, args.out, boxes=boxes, resume=args.resume, report=report,
                                  progress=not args.quiet and len(files) > 1, **where, **_fit_options(args, model)):
            if not o.ok:
                failures += 1
                print(f"aam fit: {o.error}", file=sys.stderr)
            elif o.value != "skipped" and (args.quiet or len(files) == 1):
                v, n = o.value, len(o.value["fit_status"])
                faces = f" ({n} faces; the largest:)" if n > 1 else ""
                print(f"{os.path.basename(o.item[0])}:{faces} {v['fit_status'][0]} in {v['time_ms'][0]:.1f} ms, "
                      f"residual {v['residual'][0]:.3f}, mahalanobis {v['mahalanobis'][0]:.2f}")
    print(f"fitted {len(files) - failures} of {len(files)} images" + (f" ({failures} failed)" if failures else "")
          + f"; results in {args.out}" + (f", report in {report}" if report else ""))
    return 0 if failures == 0 else 1


def evaluate(model: AAM | ASM, dataset: Dataset, boxes: Sequence[np.ndarray], fit_options: dict, *,
             show_progress: bool = False, jobs: int | None = None, client=None
             ) -> tuple[list[float], list[float], list[float], list[FitResult] | None]:
    """Fit every image of `dataset` from its box; per-image errors, times and results. Given `jobs` or a
    Dask `client`, the fits run as a batch (:func:`aam.batch.fit_boxes`) and the results are None."""
    if jobs is not None or client is not None:
        outcomes = batch.fit_boxes(model, dataset.image_paths, boxes, jobs=jobs, client=client,
                                   progress=show_progress, **fit_options)
        for o in outcomes:
            if not o.ok:
                raise AAMError(o.error)
        return ([normalised_error(o.value["points"], gt) for o, gt in zip(outcomes, dataset.shapes)],
                [normalised_error(o.value["initial_points"], gt) for o, gt in zip(outcomes, dataset.shapes)],
                [o.value["time_ms"] for o in outcomes], None)
    errors, initial, times, results = [], [], [], []
    items = list(zip(dataset.names, dataset.image_paths, dataset.shapes))
    for i, (name, _, gt) in enumerate(progress(items, desc="evaluating", enabled=show_progress)):
        result = model.fit(dataset.image(i), box=boxes[i], keep_history=False, **fit_options)
        errors.append(normalised_error(result.points, gt))
        initial.append(normalised_error(result.initial_points, gt))
        times.append(result.time_ms)
        results.append(result)
    return errors, initial, times, results


def _eval_boxes(args, dataset):
    if args.boxes:
        table = read_boxes(args.boxes)
        boxes = []
        for name, path in zip(dataset.names, dataset.image_paths):
            base = os.path.basename(path)
            if base not in table and name not in table:
                raise AAMError(f"{args.boxes}: no box for {base}")
            boxes.append(table.get(base, table.get(name)))
        return boxes, f"boxes from {args.boxes}"
    if args.perturb is not None:
        rng = np.random.default_rng(args.seed)
        s, t = args.perturb
        return ([perturbed_box(gt, rng, s, t) for gt in dataset.shapes],
                f"ground-truth boxes perturbed (scale sigma {s}, shift sigma {t}, seed {args.seed})")
    return [bounding_box(gt) for gt in dataset.shapes], "ground-truth landmark boxes"


def cmd_eval(args: argparse.Namespace) -> int:
    check_plot_path(args.ced, name="--ced")          # the outputs before the fits, not after them
    if args.json:
        output_file(args.json, name="--json")
    model = load_model(args.model)
    data = load_dataset(args.test_dir, read_images=False)
    if data.n_points != model.n_points:
        raise AAMError(f"{args.test_dir}: landmarks have {data.n_points} points, the model {model.n_points}")
    boxes, how = _eval_boxes(args, data)
    opts = _fit_options(args, model)
    with _batch_options(args) as where:
        errors, initial, times, _ = evaluate(model, data, boxes, opts, show_progress=not args.quiet, **where)
    s, s0 = summarise_errors(errors), summarise_errors(initial)
    print(f"{len(data)} images from {args.test_dir}, starts: {how}")
    print("| method | mean | median | failure rate (>0.05) | median fit time |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| start (no fitting) | {s0['mean']:.4f} | {s0['median']:.4f} | {s0['failure_rate']:.2f} | - |")
    print(f"| {opts['method']}{'' if opts.get('prior', True) else ' (no prior)'} | {s['mean']:.4f} | {s['median']:.4f} | "
          f"{s['failure_rate']:.2f} | {np.median(times):.2f} ms |")
    plot_ced({"start": initial, opts["method"]: errors}, args.ced, title=f"CED on {args.test_dir}")
    print(f"CED curve written to {args.ced}")
    if args.json:
        with _writing(args.json):
            write_text_atomic(args.json, json.dumps(
                {"summary": s, "start": s0, "median_time_ms": float(np.median(times)), "options": opts,
                 "starts": how, "per_image": dict(zip(data.names, map(float, errors)))}, indent=1))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    data_dir = Path(args.data)
    if not (data_dir / "train").is_dir() or not (data_dir / "test").is_dir():
        raise AAMError(f"{data_dir}: expected train/ and test/ folders (see data/synthetic/README.md)")
    out = Path(output_folder(args.out, name="--out"))
    output_folder(out / "overlays", name="--out")
    train, test = load_dataset(data_dir / "train"), load_dataset(data_dir / "test")
    print(f"training on {len(train)} images of {data_dir / 'train'}")
    model = AAM.train(train.images, train.shapes, contours=train.contours, progress=not args.quiet)
    with _writing(out / "model.npz"):
        model.save(out / "model.npz")
    print(summary(model))
    rng = np.random.default_rng(args.seed)
    boxes = [perturbed_box(gt, rng) for gt in test.shapes]
    opts = _fit_options(args)
    errors, initial, times, results = evaluate(model, test, boxes, opts, show_progress=not args.quiet)
    for name, (image, gt), result in zip(test.names, test, results):
        with _writing(out / "overlays" / f"{name}.pts"):
            write_pts(out / "overlays" / f"{name}.pts", result.points)
        if not cv2.imwrite(str(out / "overlays" / f"{name}_fit.png"), draw_fit(image, result, model.contours, gt)):
            raise AAMError(f"{out / 'overlays' / f'{name}_fit.png'}: OpenCV could not write the overlay")
    plot_ced({"start (perturbed box)": initial, opts["method"]: errors}, out / "ced.png",
             title="aam demo: synthetic test faces")
    s, s0 = summarise_errors(errors), summarise_errors(initial)
    text = (f"aam demo on {data_dir}: {len(train)} training / {len(test)} test faces\n"
            f"start (perturbed ground-truth box): mean error {s0['mean']:.4f}, failure rate {s0['failure_rate']:.2f}\n"
            f"{opts['method']} fit: mean error {s['mean']:.4f}, median {s['median']:.4f}, "
            f"failure rate {s['failure_rate']:.2f}, median fit time {np.median(times):.1f} ms\n")
    with _writing(out / "summary.txt"):
        write_text_atomic(out / "summary.txt", text)
    with _writing(out / "summary.json"):
        write_text_atomic(out / "summary.json", json.dumps(
            {"fit": s, "start": s0, "median_time_ms": float(np.median(times)), "options": opts}, indent=1))
    print(text, end="")
    print(f"model, overlays, CED plot and summary written to {out}/")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    if len(args.video) > 1:
        return _track_many(args)
    args.video = args.video[0]
    output_file(args.out, name="--out")
    if args.pts_dir:
        output_folder(args.pts_dir, name="--pts-dir")
    if args.overlay:
        output_file(args.overlay, name="--overlay", extensions=tuple(CODECS))
    model = load_model(args.model)
    options = {"smoothing": "one_euro" if args.smooth else None}
    if args.method:
        options["method"] = args.method
    source = int(args.video) if args.video.isdigit() else args.video
    summary = track_video(model, source, out_csv=args.out, pts_dir=args.pts_dir, overlay=args.overlay,
                          box=args.box, progress=not args.quiet, confidence=args.confidence, **options)
    print(f"{summary['frames']} frames: {summary['lost']} lost, {summary['uncertain']} uncertain, "
          f"{summary['missing']} missing; "
          f"{summary['fps']:.0f} frames/s end to end, {summary['fps_tracking']:.0f} frames/s tracking; "
          f"landmarks in {args.out}")
    if summary["ended_early"]:
        print(f"aam track: warning: {summary['source']}: the video ended after {summary['frames']} of the "
              f"{summary['expected_frames']} frames its header declares (a truncated or damaged file)",
              file=sys.stderr)
        return 1
    return 0


def _track_many(args: argparse.Namespace) -> int:
    """``aam track MODEL VIDEO VIDEO ... --out DIR``: one CSV per video, on --jobs processes."""
    for option, given in (("--pts-dir", args.pts_dir), ("--overlay", args.overlay), ("--box", args.box)):
        if given:
            raise ParameterError(f"{option} is for one video; several videos write only DIR/<stem>.csv")
    output_folder(args.out, name="--out")
    model = load_model(args.model)
    options = {"smoothing": "one_euro" if args.smooth else None, **({"method": args.method} if args.method else {})}
    report = args.report or os.path.join(args.out, "report.jsonl")
    failures = 0
    with _batch_options(args) as where:
        for o in batch.track_videos(model, args.video, args.out, resume=args.resume, report=report,
                                    progress=not args.quiet, confidence=args.confidence, **where, **options):
            if not o.ok:
                failures += 1
                print(f"aam track: {o.error}", file=sys.stderr)
    print(f"tracked {len(args.video) - failures} of {len(args.video)} videos"
          + (f" ({failures} failed)" if failures else "") + f"; CSVs in {args.out}, report in {report}")
    return 0 if failures == 0 else 1


def cmd_figures(args: argparse.Namespace) -> int:
    output_folder(args.out, name="--out")
    from .figures import write_figures
    paths = write_figures(args.out, data_dir=args.data, seed=args.seed)
    for path in paths:
        print(path)
    return 0


def _add_batch_options(p, resume=True):
    p.add_argument("--jobs", type=_integer(0, 1024), default=1, help="worker processes (0: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on this dask.distributed scheduler instead (tcp://host:port; pip install aam[distributed])")
    if resume:
        p.add_argument("--resume", action="store_true", help="skip the items whose complete outputs exist")
        p.add_argument("--report", help="JSON-lines file, one line per item: done, skipped or failed "
                                        "(default OUT/report.jsonl for a folder or several videos)")


def _add_fit_options(p):
    p.add_argument("--method", choices=("poic", "sic", "aic", "asm"), default="aic",
                   help="AAM fitter (an ASM model file always uses asm)")
    p.add_argument("--starts", type=_integer(1, MAX_STARTS), default=None,
                   help="starts tried at the coarsest level")
    p.add_argument("--finalists", type=_integer(1, MAX_STARTS), default=None,
                   help="best coarse-level starts (of each start scale) fitted on the finer levels, the least "
                        "residual kept (slower)")
    p.add_argument("--no-prior", action="store_true", help="switch the shape/appearance prior off")
    p.add_argument("--prior-weight", type=_prior_weight, default=None, metavar="W",
                   help="the shape prior's weight, a factor on the noise variance (default: the model's, else 12)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aam", description="Active Shape and Appearance Models.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train an AAM on a folder of images with landmark files")
    p.add_argument("data_dir")
    p.add_argument("--out", required=True, help="model file to write (.npz)")
    p.add_argument("--scales", type=_scales, default=(0.5, 1.0), help="level resolutions in (0, 1], e.g. 0.5,1")
    p.add_argument("--frame-pixels", type=_integer(1, MAX_FRAME_PIXELS), default=2500,
                   help="pixels of the finest reference frame")
    p.add_argument("--shape-variance", type=_fraction, default=0.98, help="fraction of the shape variance kept")
    p.add_argument("--texture-variance", type=_fraction, default=0.98, help="fraction of the texture variance kept")
    p.add_argument("--features", default="igo", choices=("igo", "intensity"))
    p.add_argument("--asm", action="store_true", help="train an Active Shape Model instead of an AAM")
    p.add_argument("--tracking", action="store_true",
                   help="also calibrate the tracker's loss thresholds on the training images (aam track)")
    p.add_argument("--jobs", type=_integer(0, 1024), default=None,
                   help="cores: 1 one thread, 2 threads, from 3 processes for the per-image work, 0 one per core "
                        "(default: one per core up to 2, threads; an ASM 1); the same model whatever the number")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("info", help="describe a model file")
    p.add_argument("model", help=MODEL_HELP)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("synth", help="write synthetic faces with exact landmarks")
    p.add_argument("out")
    p.add_argument("--n", type=_integer(1), default=60, help="number of faces")
    p.add_argument("--seed", type=_integer(0), default=0)
    p.add_argument("--size", type=_size, default=(256, 256), help="image size WIDTHxHEIGHT")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_synth)

    p = sub.add_parser("fit", help="fit a model to an image or a folder of images")
    p.add_argument("model", help=MODEL_HELP)
    p.add_argument("image", help="an image file or a folder of images")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--box", type=_box, help="face box x,y,w,h (0-based pixels)")
    g.add_argument("--boxes", help="JSON file of boxes per image name")
    g.add_argument("--detect", action="store_true", help="find the face with the Haar detector (default)")
    p.add_argument("--out", required=True, help="folder for <stem>.pts and <stem>_fit.png")
    _add_fit_options(p)
    _add_batch_options(p)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("eval", help="fit a landmarked test folder and report normalised errors")
    p.add_argument("model", help=MODEL_HELP)
    p.add_argument("test_dir")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--boxes", help="JSON file of start boxes per image name")
    g.add_argument("--perturb", type=_nonnegative, nargs=2, metavar=("S", "T"),
                   help="start from ground-truth boxes perturbed by log-scale sigma S and shift sigma T")
    p.add_argument("--seed", type=_integer(0), default=1)
    p.add_argument("--json", help="write the summary and per-image errors here")
    p.add_argument("--ced", default="ced.png", help="CED plot to write (PNG)")
    _add_fit_options(p)
    _add_batch_options(p, resume=False)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("demo", help="train on data/synthetic, fit its test faces, write overlays and a CED plot")
    p.add_argument("--data", default="data/synthetic", help="folder with train/ and test/")
    p.add_argument("--out", default="aam-demo")
    p.add_argument("--seed", type=_integer(0), default=0)
    _add_fit_options(p)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("track", help="track landmarks through a video, a camera or a folder of frames")
    p.add_argument("model", help=MODEL_HELP)
    p.add_argument("video", nargs="+", help="a video file OpenCV reads, a camera index, or a folder of images; "
                                            "or several videos")
    p.add_argument("--out", required=True, help="CSV: frame,state,quality,x0,y0,x1,y1,... (several videos: "
                                                "a folder for <stem>.csv)")
    p.add_argument("--pts-dir", help="also write one .pts file per frame here")
    p.add_argument("--overlay", help="also write a video with the landmarks drawn")
    p.add_argument("--box", type=_box, help="face box x,y,w,h in the first frame (default: detector)")
    p.add_argument("--method", choices=("poic", "sic", "aic"), help="tracking update rule (default poic)")
    p.add_argument("--smooth", action="store_true", help="One-Euro smoothing of the landmarks")
    p.add_argument("--confidence", action="store_true", help="add each point's confidence (c0,c1,...) to the CSV")
    _add_batch_options(p)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("figures", help="draw the model and a fit: modes, shape space, bases, successive guesses")
    p.add_argument("--out", required=True)
    p.add_argument("--data", default="data/synthetic", help="folder with train/ and test/")
    p.add_argument("--seed", type=_integer(0), default=0)
    p.set_defaults(func=cmd_figures)

    annotate_cli.add_parser(sub)
    space_cli.add_parsers(sub)
    return parser


def _quiet_opencv() -> None:
    """Keep OpenCV's and FFmpeg's own warnings (a damaged frame, a missing camera) off stderr, where the
    command reports each problem once, in its own words (unless the user set their log levels)."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    if "OPENCV_LOG_LEVEL" not in os.environ:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``aam`` command with `argv` (default ``sys.argv[1:]``); the exit status.

    0 on success; 1 when some of the work failed and the rest was done (an
    image of ``aam fit DIR``, a video that ended early); 2 for an error,
    reported as one line on stderr. argparse's own errors exit with status 2
    and the usage (``SystemExit``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _quiet_opencv()
    try:
        return args.func(args)
    except AAMError as exc:
        print(f"aam {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:                  # a file that cannot be written, a full disk, ...
        print(f"aam {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
