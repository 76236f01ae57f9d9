"""Face detection on the 300-W crops: how many faces each detector finds, and its time per image.

Run: ``python benchmarks/detection.py [--folders lfpw/testset,helen/trainset] [--limit N] [--threads 1]``

For every image of each folder each detector of :data:`aam.detection.DETECTORS`
runs on the image as ``cv2.imread`` gives it; a face counts as found when a box
overlaps the landmarks' box by an IoU of at least 0.3 (the boxes' conventions
differ: BlazeFace's is about the landmarks' box, Haar's larger). The detectors
alternate on every image, so they see the same machine load; the time is the
median of the calls. ``--threads`` sets OpenCV's threads (0: its default, which
the DNN module uses; 1: as a worker of ``aam fit --jobs N`` runs).
"""

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

import aam
from aam.detection import DETECTORS, detect_faces
from aam.evaluation import bounding_box

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def iou(a, b):
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    w = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    h = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    return w * h / (aw * ah + bw * bh - w * h)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folders", default="lfpw/testset,helen/trainset")
    parser.add_argument("--limit", type=int, default=None, help="the first N images of each folder")
    parser.add_argument("--threads", type=int, default=0, help="OpenCV's threads (0: its default)")
    args = parser.parse_args()
    if args.threads:
        cv2.setNumThreads(args.threads)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s)\n")
    print("| folder | images | median size | detector | found | median time | p95 time |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for folder in args.folders.split(","):
        data = aam.load_dataset(SHARED / folder, read_images=False)
        picked = range(len(data)) if args.limit is None else range(min(args.limit, len(data)))
        found = {d: 0 for d in DETECTORS}
        times = {d: [] for d in DETECTORS}
        sizes = []
        for k in picked:
            image = data.image(k)
            sizes.append(max(image.shape[:2]))
            truth = bounding_box(data.shapes[k])
            for d in (DETECTORS if k % 2 == 0 else DETECTORS[::-1]):
                t0 = time.perf_counter()
                boxes = detect_faces(image, detector=d)
                times[d].append(1e3 * (time.perf_counter() - t0))
                found[d] += any(iou(b, truth) >= 0.3 for b in boxes)
        n = len(picked)
        for d in DETECTORS:
            print(f"| {folder} | {n} | {int(np.median(sizes))} px | {d} | {found[d]} ({found[d] / n:.1%}) | "
                  f"{statistics.median(times[d]):.1f} ms | {np.percentile(times[d], 95):.1f} ms |", flush=True)


if __name__ == "__main__":
    main()
