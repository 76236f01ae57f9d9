"""AAM fitting on IMM: accuracy and speed of every fitter, with and without
the prior, from the shared perturbed boxes and from the ground-truth boxes.

Run: ``python benchmarks/bench_fitting.py [--json out.json] [--menpofit PYTHON]``

Protocol (DESIGN.md): train on persons 01-30, test on the 60 images of
persons 31-40; normalised error = mean point distance / mean of the ground
truth box's width and height; failure = error > 0.05. Times are medians of
single fits in this process after a warm-up fit, handed the image as float32
gray (converted beforehand, as the peers are timed) unless a row says it is
handed the uint8 image OpenCV reads (converted inside the fit). With ``--menpofit`` (the
python of a venv holding menpofit, see benchmarks/peer_menpofit.py) the peer
is measured in the same run on the same boxes and speed ratios are quoted.
"""

import argparse
import json
import subprocess
import sys
import time

import aam
from _common import ROOT, dump, evaluate, gt_boxes, imm_split, no_fitting, table


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json")
    parser.add_argument("--menpofit", help="python executable of a venv with menpofit")
    args = parser.parse_args()

    train, test, boxes = imm_split()
    t0 = time.perf_counter()
    model = aam.AAM.train(train.images, train.shapes, contours=train.contours)
    print(f"trained on {len(train)} IMM images in {time.perf_counter() - t0:.1f} s: {model}")

    rows = {"no fitting (mean shape in the box)": no_fitting(model, test, boxes)}
    for method in ("aic", "sic", "poic"):
        for prior in (True, False):
            rows[f"{method}{'' if prior else ' (no prior)'}"] = evaluate(model, test, boxes, method=method,
                                                                        prior=prior)
    for method in ("aic", "sic", "poic"):
        for inputs in ("uint8 gray", "uint8 BGR"):
            rows[f"{method}, handed the {inputs} image"] = evaluate(model, test, boxes, inputs=inputs, method=method)
    for method in ("aic", "sic"):
        rows[f"{method}, regressed start only"] = evaluate(model, test, boxes, method=method, n_starts=1)
    for method in ("aic", "sic", "poic"):
        rows[f"{method}, 45-start search without the start regression"] = evaluate(
            model, test, boxes, method=method, regress=False)
        rows[f"{method}, the box's start only"] = evaluate(model, test, boxes, method=method, regress=False,
                                                         n_starts=1)
    asm = aam.ASM.train(train.images, train.shapes, contours=train.contours)
    rows["asm (Active Shape Model)"] = evaluate(asm, test, boxes)
    print(table(rows, "IMM, starts from ../shared/data/boxes/imm_test_perturbed.json"))

    gt = gt_boxes(test)
    gt_rows = {"no fitting": no_fitting(model, test, gt)}
    for method in ("aic", "sic", "poic"):
        gt_rows[method] = evaluate(model, test, gt, method=method)
    gt_rows["asm"] = evaluate(asm, test, gt)
    print(table(gt_rows, "IMM, starts from the unperturbed ground-truth landmark boxes"))

    peer = None
    if args.menpofit:
        out = ROOT / "benchmarks" / ".menpofit_imm.json"
        # the setting that reproduces the menpofit figures (reference face of 120 px
        # diagonal, 95% of shape and appearance variance); menpofit's own defaults do worse here
        subprocess.run([args.menpofit, str(ROOT / "benchmarks" / "peer_menpofit.py"), "--diagonal", "120",
                        "--n-shape", "0.95", "--n-appearance", "0.95", "--json", str(out)],
                       check=True, stdout=sys.stderr)
        peer = json.loads(out.read_text())
        print(f"\n{peer['peer']}, same split and boxes, same machine and run:\n")
        print("| method | menpofit mean | aam mean | menpofit fit | aam fit | speed-up |")
        print("| --- | --- | --- | --- | --- | --- |")
        for r in peer["rows"]:
            ours = rows[r["method"]]
            print(f"| {r['method']} | {r['mean']:.3f} | {ours['mean']:.3f} | {r['median_ms']:.1f} ms | "
                  f"{ours['median_ms']:.2f} ms | {r['median_ms'] / ours['median_ms']:.1f}x |")
    dump(args.json, {"perturbed": rows, "ground_truth_box": gt_rows, "menpofit": peer})


if __name__ == "__main__":
    main()
