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

With --figures DIR it also draws, on the test persons' fitted faces: the identity and expression
modes swept over +-2 sd, a morph strip between two persons, an expression transfer and a smile edit
(the README's pictures).

Run: python benchmarks/identity_imm.py [--model cache.npz] [--json out.json] [--figures DIR]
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
from aam.space import IdentityModel, edit_photo, face_point, learn_direction, morph_frames, morph_points  # noqa: E402
from aam.space.figures import sweep_figure, tile_row, write_rows  # noqa: E402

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


def crop(image, points, margin=0.35):
    """The face and a margin around it."""
    x0, y0 = points.min(axis=0)
    x1, y1 = points.max(axis=0)
    m = margin * max(x1 - x0, y1 - y0)
    h, w = image.shape[:2]
    return image[max(0, int(y0 - m)):min(h, int(y1 + m)), max(0, int(x0 - m)):min(w, int(x1 + m))]


def draw(folder, model, test, fitted, test_pts, joint, flat_train, train_views, train_names):
    """The README's pictures, from the test persons' fitted faces."""
    os.makedirs(folder, exist_ok=True)
    ks = model.shape_model.n_modes
    index = {n: i for i, n in enumerate(test.names)}
    paths = [sweep_figure(model, joint, os.path.join(folder, "identity_expression.jpg"))]
    a, b = index["31-1m"], index["33-1m"]
    frames = morph_frames(model, test.images[a], test_pts[a], test.images[b], test_pts[b], np.linspace(0, 1, 7))
    box = np.vstack([fitted[a], fitted[b]])
    paths.append(write_rows(os.path.join(folder, "morph.jpg"), [tile_row(
        [crop(f, box) for f in frames], [f"t = {t:.2f}" for t in np.linspace(0, 1, 7)], height=220)]))
    # expression transfer: 36's identity with 33's happy expression, rendered into 36's photo
    who, how = index["36-1m"], index["33-2m"]
    x = joint.transfer(np.concatenate([test_pts[who].c, test_pts[who].b]),
                       np.concatenate([test_pts[how].c, test_pts[how].b]))
    moved, points = edit_photo(model, test.images[who], test_pts[who], c=x[:ks], b=x[ks:], ring=0.8)
    paths.append(write_rows(os.path.join(folder, "transfer.jpg"), [tile_row(
        [crop(test.images[who], fitted[who]), crop(test.images[how], fitted[how]), crop(moved, points)],
        ["identity of", "expression of", "transferred"], height=220)]))
    # a smile (shape and texture, views 1 -> 2 of persons 01-30) added to a test person's neutral face
    pair = np.isin(train_views, (1, 2))
    smile = learn_direction(flat_train[pair], (train_views[pair] == 2).tolist(), space="joint", n_shape=ks)
    face, happy = index["36-1m"], index["36-2m"]
    c, bb = smile.apply(test_pts[face].c, test_pts[face].b, 1.0)
    edited, points = edit_photo(model, test.images[face], test_pts[face], c=c, b=bb, ring=0.8)
    paths.append(write_rows(os.path.join(folder, "smile.jpg"), [tile_row(
        [crop(test.images[face], fitted[face]), crop(edited, points), crop(test.images[happy], fitted[happy])],
        ["neutral (photo)", "+1 smile (edited)", "own happy view (photo)"], height=220)]))
    print("\nfigures: " + ", ".join(paths))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file to reuse or to write (trained when missing)")
    parser.add_argument("--json", help="write the numbers here")
    parser.add_argument("--figures", help="folder for the pictures")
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

    # morphs between every two fitted test faces of view 1: ends given back, in-betweens inside the family
    ends, excess, ts = [], [], np.linspace(0, 1, 11)
    firsts = np.flatnonzero(views == 1)
    for i in firsts:
        for j in firsts[firsts > i]:
            line = morph_points(sm, test_pts[i], test_pts[j], ts)
            ends.append(max(np.abs(line[0] - fitted[i]).max(), np.abs(line[-1] - fitted[j]).max()))
            maha = [sm.mahalanobis(p) for p in line]
            excess.append(max(maha[1:-1]) - max(maha[0], maha[-1]))
    print(f"\nmorphs between {len(ends)} pairs of fitted test faces, 11 steps: ends within {max(ends):.1e} px of "
          f"the fits; largest in-between Mahalanobis minus the larger end's: {max(excess):+.2e}")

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
    if args.figures:
        draw(args.figures, model, test, fitted, test_pts, joint, flat_train, train_views, train.names)
    dump(args.json, {"rank1": results, "smile": {"before": before, "flat": after_flat, "expression": after_expr},
                     "fit_errors": errors})


if __name__ == "__main__":
    main()
