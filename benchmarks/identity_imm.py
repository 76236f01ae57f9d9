"""Identity vs expression on IMM: recognition in identity coordinates, and a learnt smile.

A model (intensities) and the identity / expression bases are learnt on persons 01-30 (their
ground-truth landmarks); the test persons 31-40 are fitted from the shared perturbed boxes and
everything below is measured on the fitted landmarks.

- Identification: gallery = view 1 of each test person, probes = views 2-6; rank-1 rate in identity
  coordinates (aam.space.IdentityModel.distance) against the flat (c, b) coordinates (Euclidean, sigma
  units), the shape coordinates alone, and the raw landmarks (similarity-aligned, Euclidean); overall
  and on the turned views 3 and 4.
- Smile: the direction from view 1 (neutral) to view 2 (happy) of persons 01-30, added to the fitted
  neutral faces of the test persons; the mean distance of their 8 mouth points (39-46) to their own
  happy view's (ground truth), after a similarity alignment of all points, in face sizes; for the
  flat shape direction and for its part in the expression basis.

Run: python benchmarks/identity_imm.py [--model cache.npz] [--json out.json]
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import aam  # noqa: E402
from aam.evaluation import face_size, normalised_error  # noqa: E402
from aam.geometry import apply_similarity, fit_similarity, invert_similarity  # noqa: E402
from aam.space import IdentityModel, face_point, learn_direction  # noqa: E402

from _common import dump, imm_split  # noqa: E402

MOUTH = list(range(39, 47))


def view(name):
    return int(name.split("-")[1][0])


def person(name):
    return int(name.split("-")[0])


def nearest_rate(gallery, g_ids, probes, p_ids, distance):
    hits = [g_ids[int(np.argmin(distance(p[None], gallery)))] == who for p, who in zip(probes, p_ids)]
    return float(np.mean(hits)) if hits else float("nan")


def euclid(a, b):
    return np.sqrt(np.sum((a - b) ** 2, axis=-1))


def mouth_error(points, target):
    aligned = apply_similarity(points, fit_similarity(points, target))
    return float(np.mean(np.linalg.norm(aligned[MOUTH] - target[MOUTH], axis=1)) / face_size(target))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file to reuse or to write (trained when missing)")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args()
    train, test, boxes = imm_split()
    t0 = time.perf_counter()
    if args.model and os.path.exists(args.model):
        model = aam.load_model(args.model)
    else:
        model = aam.AAM.train(train.images, train.shapes, contours=train.contours, detector=False,
                              features="intensity")
        if args.model:
            model.save(args.model)
    sm = model.shape_model
    print(f"model: {sm.n_modes} shape, {model.levels[-1].texture.n_modes} texture modes "
          f"({time.perf_counter() - t0:.0f} s)")
    fitted = [model.fit(im, box=box).points for im, box in zip(test.images, boxes)]
    errors = [normalised_error(p, t) for p, t in zip(fitted, test.shapes)]
    print(f"test fits: mean error {np.mean(errors):.4f} (face sizes)")

    train_pts = [face_point(model, s, im) for im, s in zip(train.images, train.shapes)]
    test_pts = [face_point(model, p, im) for im, p in zip(test.images, fitted)]
    flat_train = np.array([np.concatenate([f.c, f.b]) for f in train_pts])
    flat_test = np.array([np.concatenate([f.c, f.b]) for f in test_pts])
    ks = sm.n_modes
    shape_train, shape_test = flat_train[:, :ks], flat_test[:, :ks]
    raw_test = np.array([apply_similarity(p, invert_similarity(f.pose)).ravel() for p, f in zip(fitted, test_pts)])
    persons_train = [person(n) for n in train.names]
    ids, views = np.array([person(n) for n in test.names]), np.array([view(n) for n in test.names])

    joint = IdentityModel.train(flat_train, persons_train)
    shape_only = IdentityModel.train(shape_train, persons_train)
    print(f"identity model on (c, b): {joint.n_identity} identity, {joint.n_expression} expression modes; "
          f"on c: {shape_only.n_identity} identity, {shape_only.n_expression} expression modes")
    gallery = views == 1
    rows = {
        "identity coords (c, b)": (flat_test, joint.distance),
        "identity coords (c)": (shape_test, shape_only.distance),
        "flat (c, b)": (flat_test, euclid),
        "flat c": (shape_test, euclid),
        "raw landmarks (aligned)": (raw_test, euclid),
    }
    results = {}
    print("\nIdentification, IMM persons 31-40 (fitted): gallery view 1, probes views 2-6; rank-1 rate")
    print("| coordinates | views 2-6 | views 3, 4 (turned) | views 2, 5, 6 |")
    print("| --- | --- | --- | --- |")
    for name, (x, dist) in rows.items():
        rates = []
        for probe_views in ((2, 3, 4, 5, 6), (3, 4), (2, 5, 6)):
            probe = np.isin(views, probe_views)
            rates.append(nearest_rate(x[gallery], ids[gallery], x[probe], ids[probe], dist))
        results[name] = rates
        print(f"| {name} | {rates[0]:.2f} | {rates[1]:.2f} | {rates[2]:.2f} |")
    print(f"(chance: {1 / gallery.sum():.2f}; {int((~gallery).sum())} probes)")

    # the smile: views 1 -> 2 of persons 01-30 (ground truth), shape coordinates
    train_views = np.array([view(n) for n in train.names])
    pair = np.isin(train_views, (1, 2))
    smile = learn_direction(shape_train[pair], (train_views[pair] == 2).tolist(), space="shape", name="smile")
    shape_ident = IdentityModel.train(shape_train, persons_train)
    e = shape_ident.expression
    smile_expr = (smile.vector @ e.T) @ e            # its part in the expression basis
    print(f"\nsmile: flat direction |d| = {np.linalg.norm(smile.vector):.2f} sigma, its part in the expression "
          f"basis {np.linalg.norm(smile_expr):.2f} sigma ({shape_ident.n_expression} expression modes)")
    truth = dict(zip(test.names, test.shapes))
    before, after_flat, after_expr = [], [], []
    for name, f, p in zip(test.names, test_pts, fitted):
        happy = name.replace(f"-{view(name)}", "-2", 1)
        if view(name) != 1 or happy not in truth:
            continue
        target = truth[happy]
        before.append(mouth_error(p, target))
        after_flat.append(mouth_error(f.points(sm, f.c + smile.vector), target))
        after_expr.append(mouth_error(f.points(sm, f.c + smile_expr), target))
    print("\nSmile added to the fitted neutral faces of persons 31-40: mouth points to their own happy view "
          "(after a similarity alignment), face sizes")
    print("| direction | before | after | change |")
    print("| --- | --- | --- | --- |")
    for label, after in (("flat shape modes", after_flat), ("expression basis", after_expr)):
        print(f"| {label} | {np.mean(before):.4f} | {np.mean(after):.4f} | "
              f"{100 * (np.mean(after) / np.mean(before) - 1):+.0f}% |")
    print(f"({len(before)} test persons)")
    dump(args.json, {"rank1": results, "smile": {"before": before, "flat": after_flat, "expression": after_expr},
                     "fit_errors": errors})


if __name__ == "__main__":
    main()
