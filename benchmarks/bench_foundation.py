"""Warp speed against scikit-image, and AAM training time on IMM.

Run: ``python benchmarks/bench_foundation.py`` (reads ../shared/data/imm_face_db).
Prints a table; times are medians over repeats, and the speedup compares the
two warps in the same run on the same image, shapes and frame.
"""

import sys
import time
import warnings
from pathlib import Path

import numpy as np

import aam
from aam.validation import as_gray

ROOT = Path(__file__).resolve().parents[1]
IMM = ROOT.parent / "shared" / "data" / "imm_face_db"


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main():
    if not IMM.is_dir():
        sys.exit(f"IMM data not found at {IMM}")
    from skimage.transform import PiecewiseAffineTransform, warp as sk_warp

    data = aam.load_dataset(IMM)
    train = data.subset(lambda name: int(name[:2]) <= 30)
    image = as_gray(data.images[0])                                # 640x480
    mean = aam.ShapeModel.train(train.shapes).mean
    warp = aam.PiecewiseAffineWarp.from_shape(mean, n_pixels=10000)
    target = data.shapes[0]
    w, h = warp.frame_size

    def ours():
        return warp.sample(image, target)

    def skimage():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            tform = PiecewiseAffineTransform()
            tform.estimate(warp.reference_shape, target)
        return sk_warp(image, tform, output_shape=(h, w), order=1, preserve_range=True)

    diff = np.abs(skimage()[warp.mask] - ours())
    t_ours = median_time(ours, 500)
    t_sk = median_time(skimage, 20)
    t_render = median_time(lambda: warp.render(ours(), target, image_size=(640, 480)), 100)

    t0 = time.perf_counter()
    model = aam.AAM.train(train.images, train.shapes)
    t_train = time.perf_counter() - t0

    print(f"image 640x480, reference frame {w}x{h} with {warp.n_pixels} pixels, {len(mean)} points\n")
    print("| operation | time | vs scikit-image |")
    print("| --- | --- | --- |")
    print(f"| aam PiecewiseAffineWarp.sample | {1e3 * t_ours:.3f} ms | {t_sk / t_ours:.0f}x faster |")
    print(f"| skimage PiecewiseAffineTransform + warp | {1e3 * t_sk:.2f} ms | 1x |")
    print(f"| aam PiecewiseAffineWarp.render (640x480) | {1e3 * t_render:.2f} ms | |")
    print(f"| AAM.train, IMM persons 01-30 ({len(train)} images, scales {model.scales}) | {t_train:.2f} s | |")
    print(f"\nmax |aam - skimage| inside the mask: {diff.max():.4f} gray levels (mean {diff.mean():.5f})")
    print(model)


if __name__ == "__main__":
    main()
