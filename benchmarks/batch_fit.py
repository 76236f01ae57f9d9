"""``aam fit`` over a folder with ``--jobs 2`` against ``--jobs 1``: throughput, and identical ``.pts`` files.

Run: ``python benchmarks/batch_fit.py [--folder DIR] [--limit N] [--rounds 1] [--model face68]``

Default folder: the 300-W LFPW test set (224 images, faces found by the
model's detector, every face fitted). Each trial is the whole command in a
new process, timed from outside (start, import, model load, the batch, exit);
the trials alternate ``--jobs 1`` / ``--jobs 2`` in each round, so both see
the same machine load, which the table reports (``os.getloadavg`` before and
after each trial). The ``.pts`` files of every trial are compared byte for
byte with the first ``--jobs 1`` trial's. Two throughputs: the whole
command's (images over its wall time), and the batch's (images per second
over the middle 90 % of the overlays written, each image's last output):
what an archive of many thousand images gets, where the command's start
(about a second) no longer counts.

On a machine shared with other work the cores are not ours to have: before
each round a calibration runs a pure-Python busy loop in 1 and then in 2
processes for the same time, and reports how many loops 2 processes did
against 1 -- the most any ``--jobs 2`` could gain at that moment.
"""

import argparse
import filecmp
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def trial(model, folder, out, jobs):
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "aam", "fit", model, str(folder), "--out", str(out),
                           "--jobs", str(jobs), "--quiet"], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if proc.returncode:
        print(f"--jobs {jobs}: exit {proc.returncode}: {proc.stderr.strip()[-400:]}", file=sys.stderr)
    return seconds, proc.returncode, proc.stdout.strip().splitlines()[-1:], (load, os.getloadavg()[0])


def _spin(seconds, queue):
    n, end = 0, time.perf_counter() + seconds
    while time.perf_counter() < end:
        n += 1
    queue.put(n)


def parallelism(seconds=2.0):
    """Busy-loop iterations of 2 processes over 1 in the same time: the machine's spare parallelism now."""
    import multiprocessing
    done = []
    for k in (1, 2):
        queue = multiprocessing.Queue()
        procs = [multiprocessing.Process(target=_spin, args=(seconds, queue)) for _ in range(k)]
        for p in procs:
            p.start()
        done.append(sum(queue.get() for _ in procs))
        for p in procs:
            p.join()
    return done[1] / done[0]


def batch_rate(out):
    """Images per second over the middle 90 % of the overlays written (each image's last output, by
    modification time): the batch's own throughput, without the command's start (imports, the model,
    the workers) and its last image."""
    times = sorted(p.stat().st_mtime_ns for p in out.glob("*_fit.png"))
    first, last = len(times) // 20, len(times) - 1 - len(times) // 20
    if last <= first or times[last] <= times[first]:
        return float("nan")
    return (last - first) / ((times[last] - times[first]) * 1e-9)


def same_pts(a, b):
    names = sorted(p.name for p in a.glob("*.pts"))
    if names != sorted(p.name for p in b.glob("*.pts")):
        return False
    return all(filecmp.cmp(a / n, b / n, shallow=False) for n in names)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, default=SHARED / "lfpw" / "testset")
    parser.add_argument("--limit", type=int, default=None, help="only the first N images (a copy of them)")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--model", default="face68")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="aam-batch-") as tmp:
        tmp = Path(tmp)
        folder = args.folder
        images = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".jpg", ".png", ".jpeg", ".bmp"))
        if args.limit:
            folder = tmp / "images"
            folder.mkdir()
            for p in images[:args.limit]:
                shutil.copyfile(p, folder / p.name)
            images = images[:args.limit]
        rows, reference, spare = {1: [], 2: []}, None, []
        for r in range(args.rounds):
            spare.append(parallelism())
            print(f"round {r}: 2 busy processes did {spare[-1]:.2f}x the work of 1", file=sys.stderr)
            for jobs in (1, 2):
                out = tmp / f"out{r}_{jobs}"
                seconds, status, last, load = trial(args.model, folder, out, jobs)
                reference = reference or out
                rows[jobs].append((seconds, status, same_pts(out, reference), load, last, batch_rate(out)))
                print(f"round {r} --jobs {jobs}: {seconds:.1f} s, exit {status}, load {load[0]:.2f} -> "
                      f"{load[1]:.2f}, {rows[jobs][-1][5]:.1f} images/s in the batch; {last[0] if last else ''}",
                      file=sys.stderr)
        n = len(images)
        print(f"\naam fit over {n} images of {args.folder} (model {args.model}), {os.cpu_count()} cores, "
              f"{args.rounds} round(s); load averages (1 min) around the trials\n")
        print("| --jobs | median wall | images/s (command) | images/s (batch) | exit | .pts identical to --jobs 1 "
              "| load before -> after |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        medians, rates = {}, {}
        for jobs, trials in rows.items():
            medians[jobs] = statistics.median(t[0] for t in trials)
            rates[jobs] = statistics.median(t[5] for t in trials)
            loads = ", ".join(f"{t[3][0]:.2f} -> {t[3][1]:.2f}" for t in trials)
            print(f"| {jobs} | {medians[jobs]:.1f} s | {n / medians[jobs]:.2f} | {rates[jobs]:.2f} | "
                  f"{sorted({t[1] for t in trials})} | {all(t[2] for t in trials)} | {loads} |")
        print(f"\nthroughput --jobs 2 / --jobs 1: {medians[1] / medians[2]:.2f}x the whole command's (by round: "
              f"{', '.join(f'{a[0] / b[0]:.2f}' for a, b in zip(rows[1], rows[2]))}), {rates[2] / rates[1]:.2f}x "
              f"the batch's (middle 90 % of the overlays written; by round: "
              f"{', '.join(f'{b[5] / a[5]:.2f}' for a, b in zip(rows[1], rows[2]))}); the machine's spare "
              f"parallelism (2 busy processes / 1, before each round): {', '.join(f'{v:.2f}x' for v in spare)}")


if __name__ == "__main__":
    main()
