"""Time to the first landmark: process start to the 68 points of one photo, aam against dlib.

Run: ``python benchmarks/first_landmark.py [--photo IMAGE] [--rounds 5] [--dlib-python /path/to/venv/bin/python]``

Each trial is a new process that imports the library, loads its 68-point
model, detects the face and fits it, then exits; the wall time of the whole
process is measured from outside, and the child reports its phases. aam runs
with its bundled ``face68`` model and BlazeFace; dlib (in its own venv, never
a dependency: ``pip install dlib-bin face_recognition_models``) with its HOG
detector and ``shape_predictor_68_face_landmarks.dat`` (95 MB).

- *cold*: the first process after the package's caches are removed (every
  ``__pycache__`` of the package, which holds the bytecode and any numba
  cache files, as on a fresh install); for dlib, its first run here;
- *warm*: a later process.

Cold and warm trials of both libraries alternate in each round, so they see
the same machine load; the table gives medians over the rounds. ``--compare
TREE`` adds the same trials of another source tree of aam (a built checkout of
an earlier commit, put first on ``PYTHONPATH``), for a paired A/B.

The children run with bytecode writing on (``PYTHONDONTWRITEBYTECODE`` removed),
as on a user's machine: with it set, every process compiles every module again.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

AAM_CHILD = r"""
import time; t0 = time.perf_counter()
import cv2, aam; t1 = time.perf_counter()
image = cv2.imread(PHOTO); model = aam.load_model("face68"); t2 = time.perf_counter()
result = model.fit(image); t3 = time.perf_counter()
import json; print(json.dumps({"import": t1 - t0, "load": t2 - t1, "fit": t3 - t2, "points": result.points.tolist()}))
"""

DLIB_CHILD = r"""
import time; t0 = time.perf_counter()
import cv2, dlib, face_recognition_models as frm; t1 = time.perf_counter()
image = cv2.imread(PHOTO); rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
detector = dlib.get_frontal_face_detector(); predictor = dlib.shape_predictor(frm.pose_predictor_model_location())
t2 = time.perf_counter()
rects = detector(rgb, 1)
shape = predictor(rgb, rects[0]) if len(rects) else None; t3 = time.perf_counter()
points = [[p.x, p.y] for p in shape.parts()] if shape is not None else []
import json; print(json.dumps({"import": t1 - t0, "load": t2 - t1, "fit": t3 - t2, "points": points}))
"""


def clear_caches(package: Path) -> int:
    """Remove the package's ``__pycache__`` folders (bytecode, numba caches); how many."""
    folders = [p for p in package.rglob("__pycache__") if p.is_dir()]
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    return len(folders)


def trial(python: str, child: str, photo: str, env: dict) -> dict:
    """One process: its wall time and the phases it reports."""
    code = child.replace("PHOTO", repr(photo))
    t0 = time.perf_counter()
    done = subprocess.run([python, "-c", code], capture_output=True, text=True, env=env, cwd="/")
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{python}: the trial failed:\n{done.stderr[-2000:]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    out["wall"] = wall
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photo", default=str(SHARED / "lfpw" / "testset" / "image_0001.jpg"))
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--python", default=sys.executable, help="the interpreter with aam installed")
    parser.add_argument("--dlib-python", help="an interpreter with dlib-bin and face_recognition_models")
    parser.add_argument("--compare", help="another built source tree of aam to time in the same rounds")
    args = parser.parse_args()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    trees = {"aam": env}
    if args.compare:
        trees[f"aam {args.compare}"] = dict(env, PYTHONPATH=os.path.abspath(args.compare))
    packages = {name: Path(subprocess.run([args.python, "-c", "import aam, os; print(os.path.dirname(aam.__file__))"],
                                          capture_output=True, text=True, check=True, env=tree_env,
                                          cwd="/").stdout.strip()) for name, tree_env in trees.items()}
    rows = {f"{name}, {kind}": [] for name in trees for kind in ("cold", "warm")}
    rows.update({"dlib, first": [], "dlib, warm": []})
    for r in range(args.rounds):
        for name, tree_env in trees.items():
            clear_caches(packages[name])
            rows[f"{name}, cold"].append(trial(args.python, AAM_CHILD, args.photo, tree_env))
            rows[f"{name}, warm"].append(trial(args.python, AAM_CHILD, args.photo, tree_env))
        if args.dlib_python:
            if r == 0:
                rows["dlib, first"].append(trial(args.dlib_python, DLIB_CHILD, args.photo, env))
            rows["dlib, warm"].append(trial(args.dlib_python, DLIB_CHILD, args.photo, env))
    print(f"photo: {args.photo}; {args.rounds} rounds; medians in seconds\n")
    print("| run | process start to landmarks | import | model load | detect + fit |")
    print("| --- | --- | --- | --- | --- |")
    for name, trials in rows.items():
        if trials:
            med = {k: statistics.median(t[k] for t in trials) for k in ("wall", "import", "load", "fit")}
            print(f"| {name} | {med['wall']:.2f} | {med['import']:.2f} | {med['load']:.2f} | {med['fit']:.3f} |")
    if rows["dlib, warm"]:
        a = np.array(rows["aam, warm"][-1]["points"])
        d = np.array(rows["dlib, warm"][-1]["points"])
        if a.shape == d.shape:
            size = np.mean(np.ptp(d, axis=0))
            print(f"\naam against dlib on this photo: mean point distance {np.mean(np.hypot(*(a - d).T)) / size:.3f} "
                  f"of the face size")


if __name__ == "__main__":
    main()
