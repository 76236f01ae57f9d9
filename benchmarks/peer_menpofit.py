"""Peer figures: menpofit's holistic AAM on the IMM split, from the shared start boxes.

This script runs in its own virtual environment and does not import ``aam``:
menpofit 0.7.1 / menpo 0.11.1 need numpy<2 and scipy<1.14.  Create the venv
with (Python 3.11)::

    python3 -m venv /tmp/menpofit-venv
    /tmp/menpofit-venv/bin/pip install "menpofit==0.7.1" "menpo==0.11.1" \\
        "numpy<2" "scipy<1.14" "opencv-python-headless<4.11"

(opencv is optional for menpo; without it menpo warns and falls back to scipy
for its affine warps, i.e. the image rescaling done before each fit.)

Run from the repository root::

    /tmp/menpofit-venv/bin/python benchmarks/peer_menpofit.py --json /tmp/menpofit_imm.json

What it does: reads the IMM face database (``PP-Vs.jpg`` + ``PP-Vs.asf``,
58 points, pixel = relative coordinate x image width / height), trains one
menpofit ``HolisticAAM`` on persons 01-30 (180 grayscale images, intensity
features, menpofit's default ``diagonal=None`` and ``scales=(0.5, 1.0)``),
then fits the 60 images of persons 31-40 with ``LucasKanadeAAMFitter`` and
each of the AIC, SIC and POIC algorithms, starting each fit from the shared
perturbed box via ``fitter.fit_from_bb``.  Error: mean point-to-point distance
over the mean of the width and height of the ground-truth landmark box;
failure: error > 0.05; time: median over the 60 images of the fit call alone,
after one warm-up fit per algorithm.  Training uses whatever threads numpy's
BLAS takes (both cores); the fits run one after another in this process, so
each timed fit has the machine to itself.

Options (all default to menpofit's own defaults): ``--diagonal`` (reference
frame size), ``--n-shape`` / ``--n-appearance`` (components the fitter uses: a
count, a variance fraction such as 0.95, or one value per scale as ``5,15``),
``--max-iters`` (over all scales; menpofit's default 20, i.e. 10 per scale).
With the defaults menpofit keeps every component (112 shape, 179 appearance)
and a ~29,500-pixel frame; ``--diagonal 120 --n-shape 0.95 --n-appearance
0.95`` is a leaner setting worth quoting beside it.

menpo stores points as (y, x); every conversion to and from our (x, y)
pixel arrays goes through `to_menpo` / `from_menpo` below.
"""

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_IMM = ROOT.parent / "shared" / "data" / "imm_face_db"
DEFAULT_BOXES = ROOT.parent / "shared" / "data" / "boxes" / "imm_test_perturbed.json"
FAILURE = 0.05
ALGORITHMS = [  # (row name, class name in menpofit.aam)
    ("aic", "AlternatingInverseCompositional"),
    ("sic", "SimultaneousInverseCompositional"),
    ("poic", "ProjectOutInverseCompositional"),
]


def read_asf_points(path, width, height):
    """(N, 2) array of (x, y) pixels from an IMM .asf file."""
    rows = []
    count = None
    for line in Path(path).read_text(encoding="latin-1").splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if count is None:
            count = int(s)
            continue
        if len(rows) == count:
            break
        fields = s.split()
        rows.append((float(fields[2]) * width, float(fields[3]) * height))
    if count is None or len(rows) != count:
        raise ValueError(f"{path}: expected {count} point rows, read {len(rows)}")
    return np.array(rows, dtype=np.float64)


def to_menpo(xy):
    """Our (x, y) points -> menpo PointCloud, which keeps (y, x)."""
    from menpo.shape import PointCloud
    return PointCloud(np.asarray(xy, dtype=np.float64)[:, ::-1].copy())


def from_menpo(shape):
    """menpo PointCloud (y, x) -> our (N, 2) (x, y) array."""
    return np.asarray(shape.points, dtype=np.float64)[:, ::-1].copy()


def box_to_menpo(box):
    """(x, y, w, h) 0-based pixel box -> menpo bounding box graph in (y, x)."""
    from menpo.shape import bounding_box
    x, y, w, h = (float(v) for v in box)
    return bounding_box((y, x), (y + h, x + w))


def normalised_error(points, gt):
    size = 0.5 * ((gt[:, 0].max() - gt[:, 0].min()) + (gt[:, 1].max() - gt[:, 1].min()))
    return float(np.linalg.norm(points - gt, axis=1).mean() / size)


def load_imm(folder, persons):
    """[(name, grayscale menpo Image with group 'gt', gt (x, y) array)] for the given persons."""
    import menpo.io as mio
    out = []
    for jpg in sorted(Path(folder).glob("*.jpg")):
        if int(jpg.name[:2]) not in persons:
            continue
        image = mio.import_image(jpg, landmark_resolver=None)
        if image.n_channels == 3:
            image = image.as_greyscale(mode="luminosity")
        gt = read_asf_points(jpg.with_suffix(".asf"), image.width, image.height)
        image.landmarks["gt"] = to_menpo(gt)
        out.append((jpg.name, image, gt))
    return out


def components(text):
    """--n-shape / --n-appearance value: None (all), an int count, a float variance
    fraction, or a comma list of those, one per scale (coarse to fine)."""
    if text is None or text.lower() == "all":
        return None
    parts = [float(v) if "." in v else int(v) for v in text.split(",")]
    return parts[0] if len(parts) == 1 else parts


def summarise(errors, times_ms):
    e = np.asarray(errors)
    return {"mean": float(e.mean()), "median": float(np.median(e)),
            "failure_rate": float(np.mean(e > FAILURE)),
            "median_ms": float(np.median(times_ms)) if times_ms else None}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("imm", nargs="?", default=str(DEFAULT_IMM), help="IMM face database folder")
    p.add_argument("--boxes", default=str(DEFAULT_BOXES), help="start boxes JSON")
    p.add_argument("--max-iters", type=int, default=20,
                   help="fit_from_bb max_iters, over all scales (menpofit's default 20)")
    p.add_argument("--diagonal", type=float, default=None,
                   help="HolisticAAM diagonal of the reference frame in pixels (default: None, menpofit's "
                        "default: the mean training shape's own size)")
    p.add_argument("--n-shape", type=components, default=None,
                   help="fitter's n_shape: count, variance fraction or comma list per scale "
                        "(default: all, menpofit's default)")
    p.add_argument("--n-appearance", type=components, default=None,
                   help="fitter's n_appearance, as --n-shape (default: all, menpofit's default)")
    p.add_argument("--only", help="comma list of methods to run (aic, sic, poic); default all")
    p.add_argument("--json", help="write the numbers to this file")
    args = p.parse_args(argv)

    warnings.filterwarnings("ignore", category=UserWarning, module="menpo")
    import menpo
    import menpofit
    import menpofit.aam as mfaam
    from menpo.feature import no_op
    from menpofit.fitter import align_shape_with_bounding_box

    if not Path(args.imm).is_dir():
        sys.exit(f"IMM data not found at {args.imm}")
    with open(args.boxes, encoding="utf-8") as f:
        boxes = json.load(f)["boxes"]

    train = load_imm(args.imm, range(1, 31))
    test = load_imm(args.imm, range(31, 41))
    if len(train) != 180 or len(test) != 60:
        sys.exit(f"expected 180 training and 60 test images, found {len(train)} and {len(test)}")
    missing = [name for name, _, _ in test if name not in boxes]
    if missing:
        sys.exit(f"{args.boxes}: no box for {', '.join(missing)}")
    print(f"menpo {menpo.__version__}, menpofit {menpofit.__version__}, numpy {np.__version__}")

    t0 = time.perf_counter()
    aam = mfaam.HolisticAAM([im for _, im, _ in train], group="gt", holistic_features=no_op,
                            diagonal=args.diagonal, scales=(0.5, 1.0), verbose=False)
    train_s = time.perf_counter() - t0
    print(f"trained HolisticAAM on {len(train)} images in {train_s:.1f} s; scales {aam.scales}, "
          f"shape components {[m.n_active_components for m in aam.shape_models]}, "
          f"appearance components {[m.n_active_components for m in aam.appearance_models]}, "
          f"reference frame pixels {[m.mean().n_true_pixels() for m in aam.appearance_models]}")

    # the start shape fit_from_bb uses: the reference shape aligned to the box
    start_errors = []
    for name, _, gt in test:
        init = align_shape_with_bounding_box(aam.reference_shape, box_to_menpo(boxes[name]))
        start_errors.append(normalised_error(from_menpo(init), gt))
    start = summarise(start_errors, [])

    rows, per_image, used = [], {}, None
    wanted = set(args.only.split(",")) if args.only else {k for k, _ in ALGORITHMS}
    for key, cls_name in ALGORITHMS:
        if key not in wanted:
            continue
        fitter = mfaam.LucasKanadeAAMFitter(aam, lk_algorithm_cls=getattr(mfaam, cls_name),
                                            n_shape=args.n_shape, n_appearance=args.n_appearance)
        _, warm_image, _ = test[0]
        fitter.fit_from_bb(warm_image, box_to_menpo(boxes[test[0][0]]), max_iters=args.max_iters)
        errors, times = [], []
        for name, image, gt in test:
            bb = box_to_menpo(boxes[name])
            t = time.perf_counter()
            result = fitter.fit_from_bb(image, bb, max_iters=args.max_iters)
            times.append(1000.0 * (time.perf_counter() - t))
            errors.append(normalised_error(from_menpo(result.final_shape), gt))
        row = {"method": key, **summarise(errors, times)}
        rows.append(row)
        per_image[key] = dict(zip((n for n, _, _ in test), errors))
        used = ([m.n_active_components for m in aam.shape_models],
                [m.n_active_components for m in aam.appearance_models])
        print(f"  {cls_name} (shape / appearance components per scale {used[0]} / {used[1]}): "
              f"mean {row['mean']:.4f}, median {row['median']:.4f}, "
              f"fail {row['failure_rate']:.2f}, {row['median_ms']:.1f} ms", flush=True)

    print()
    print(f"menpofit {menpofit.__version__} HolisticAAM (intensities, scales (0.5, 1.0)), IMM persons 31-40, "
          f"starts from {Path(args.boxes).name}, max_iters {args.max_iters}, "
          f"diagonal {args.diagonal}, n_shape {args.n_shape or 'all'}, n_appearance {args.n_appearance or 'all'}")
    print("| method | mean | median | failure rate (>0.05) | median fit time |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| start (no fitting) | {start['mean']:.4f} | {start['median']:.4f} | {start['failure_rate']:.2f} | - |")
    for row in rows:
        print(f"| menpofit {row['method'].upper()} | {row['mean']:.4f} | {row['median']:.4f} | "
              f"{row['failure_rate']:.2f} | {row['median_ms']:.1f} ms |")

    if args.json:
        doc = {"peer": f"menpofit {menpofit.__version__} holistic AAM", "rows": rows,
               "start": {k: v for k, v in start.items() if k != "median_ms"},
               "settings": {"menpo": menpo.__version__, "numpy": np.__version__, "train_images": len(train),
                            "test_images": len(test), "holistic_features": "no_op", "diagonal": args.diagonal,
                            "scales": list(aam.scales), "max_iters": args.max_iters,
                            "n_shape": args.n_shape, "n_appearance": args.n_appearance,
                            "components_used": used,
                            "boxes": Path(args.boxes).name, "train_seconds": round(train_s, 1)},
                "per_image": per_image}
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
        print(f"numbers written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
