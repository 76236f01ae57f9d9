"""Moving in the space: morphs, the geometry-only edit, directions, identity vs expression, recognition, the CLI."""

import json

import cv2
import numpy as np
import pytest

import aam
from aam.cli import main
from aam.errors import ModelFileError, ParameterError, ShapeError
from aam.space import (Direction, IdentityModel, edit_photo, face_point, face_ring, learn_direction, load_direction,
                       mode_direction, morph_point, morph_points, parse_mode_edit, rank1_rate, warp_face)
from aam.synthetic.faces import Pose, face_shape, sample_expression, sample_identity

from conftest import SYNTHETIC


@pytest.fixture(scope="module")
def faces(train):
    """A shape model of the synthetic training faces and its Delaunay triangles."""
    sm = aam.ShapeModel.train(train.shapes)
    return sm, aam.warp.triangulate(sm.mean)


@pytest.fixture(scope="module")
def model(train):
    """A small intensity AAM of 16 synthetic faces."""
    return aam.AAM.train(train.images[:16], train.shapes[:16], contours=train.contours, detector=False,
                         features="intensity", frame_pixels=1200, start_regression=False)


# -- morphs -----------------------------------------------------------------
def test_morph_gives_back_the_ends_and_stays_in_the_family(faces, train):
    sm, _ = faces
    rng = np.random.default_rng(3)
    ts = np.linspace(0, 1, 11)
    for i, j in ((0, 1), (2, 9), (5, 40)):
        pa = train.shapes[i] + rng.normal(0, 0.7, train.shapes[i].shape)      # off the model: a residual
        pb = train.shapes[j] + rng.normal(0, 0.7, train.shapes[j].shape)
        a, b = face_point(sm, pa), face_point(sm, pb)
        line = morph_points(sm, a, b, ts)
        assert np.abs(line[0] - pa).max() < 1e-6 and np.abs(line[-1] - pb).max() < 1e-6
        ends = max(np.linalg.norm(a.c), np.linalg.norm(b.c))
        coords = [np.linalg.norm(morph_point(a, b, t).c) for t in ts]
        assert max(coords) <= ends + 1e-12
        measured = [sm.mahalanobis(p) for p in line]                         # re-projected from the points
        assert max(measured) <= ends * (1 + 1e-6)
        assert min(measured[1:-1]) < ends                                    # and in between, inside


def test_morph_refuses_mismatched_points(faces, train):
    sm, _ = faces
    with pytest.raises(ShapeError, match="68 points"):
        face_point(sm, train.shapes[0][:60])
    other = aam.ShapeModel.train([s[:30] for s in train.shapes])
    with pytest.raises(ShapeError, match="different models"):
        morph_point(face_point(sm, train.shapes[0]), face_point(other, train.shapes[1][:30]), 0.5)


# -- the geometry-only edit --------------------------------------------------
def _ring_mask(shape, ring_points):
    mask = np.zeros(shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(ring_points * 256).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=8)
    return mask.astype(bool)


def _seam(before, after, inside):
    """The largest jump of `after` across the edge of the mask `inside`, and the largest difference of
    neighbouring pixels of `before` within 3 pixels of that edge."""
    before, after = before.astype(int), after.astype(int)
    grown = cv2.dilate(inside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    edge = grown & ~cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    band = cv2.dilate(edge.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    steps = ((0, 1), (1, 0))
    ys, xs = np.nonzero(edge[1:-1, 1:-1])
    jump = max(np.abs(after[ys + 1, xs + 1] - after[ys + 1 + dy, xs + 1 + dx]).max() for dy, dx in steps + ((0, -1), (-1, 0)))
    ys, xs = np.nonzero(band[1:-1, 1:-1])
    own = max(np.abs(before[ys + 1, xs + 1] - before[ys + 1 + dy, xs + 1 + dx]).max() for dy, dx in steps)
    return jump, own


def test_geometry_edit_leaves_the_outside_untouched_and_has_no_seam(faces, train):
    sm, tris = faces
    image, points = train[3]
    c, pose = sm.project(points)
    new_points = sm.instance(c + np.eye(sm.n_modes)[0] * 2.0, pose)        # two sigmas along mode 1
    assert np.abs(new_points - points).max() > 5
    out = warp_face(image, points, new_points, tris, ring=0.5)
    ring_points, _ = face_ring(points, tris, ring=0.5)
    inside = _ring_mask(image.shape, ring_points)
    near = cv2.dilate(inside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert np.array_equal(out[~near], image[~near])                           # exactly untouched
    assert not np.array_equal(out[inside], image[inside])
    # the seam: across the ring's edge, jumps no larger than the photo's own there; on the photo and on a
    # smooth picture, whose own differences are a gray level or two, so that any seam would show
    ys, xs = np.mgrid[:256, :256]
    smooth = np.round(128 + 60 * np.sin(xs / 9.0) * np.cos(ys / 13.0)).astype(np.uint8)
    for before in (cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), smooth):
        jump, own = _seam(before, warp_face(before, points, new_points, tris, ring=0.5), inside)
        assert jump <= own
    face = np.zeros(image.shape[:2], np.uint8)                               # a paste of the warped face alone
    cv2.fillConvexPoly(face, cv2.convexHull(np.round(new_points).astype(np.int32)), 1)
    face = face.astype(bool)
    pasted = smooth.copy()
    pasted[face] = warp_face(smooth, points, new_points, tris, ring=0.5)[face]
    jump, own = _seam(smooth, pasted, face)
    assert jump > 2 * own                                                    # would show
    # and the face moved: the edited photo at the new points looks like the photo at the old ones
    warp = aam.PiecewiseAffineWarp.from_shape(sm.mean, n_pixels=3000, triangles=tris)
    gray = aam.validation.as_gray(image)
    moved = np.abs(warp.sample(aam.validation.as_gray(out), new_points) - warp.sample(gray, points)).mean()
    unmoved = np.abs(warp.sample(gray, new_points) - warp.sample(gray, points)).mean()
    assert moved < 0.4 * unmoved


def test_geometry_edit_errors(faces, train):
    sm, tris = faces
    image, points = train[0]
    with pytest.raises(ParameterError, match="outside the 256 x 256 image"):
        warp_face(image, points, points + [300, 0], tris)
    centre = points.mean(axis=0)
    with pytest.raises(ParameterError, match="past its ring"):
        warp_face(image, points, centre + 1.4 * (points - centre), tris, ring=0.2)
    with pytest.raises(ShapeError, match="expected 68 points"):
        warp_face(image, points, points[:60], tris)


# -- directions --------------------------------------------------------------
def test_learnt_directions_recover_a_known_direction(tmp_path):
    rng = np.random.default_rng(0)
    truth = rng.normal(size=12)
    labels = rng.uniform(0, 5, 400)
    coords = rng.normal(size=(400, 12)) + labels[:, None] * truth
    d = learn_direction(coords, labels, space="shape", name="age")
    assert np.linalg.norm(d.vector - truth) < 0.1 * np.linalg.norm(truth)
    classes = np.where(rng.random(400) < 0.5, "smile", "neutral")
    coords = rng.normal(size=(400, 12)) + (classes == "smile")[:, None] * truth
    d = learn_direction(coords, classes, space="shape", positive="smile")
    assert np.linalg.norm(d.vector - truth) < 0.15 * np.linalg.norm(truth)
    c, b = d.apply(np.zeros(12), (), k=2.0)
    assert np.allclose(c, 2 * d.vector) and b.size == 0
    d.save(tmp_path / "smile.json")
    back = load_direction(tmp_path / "smile.json")
    assert np.array_equal(back.vector, d.vector) and back.space == "shape" and back.name == ""


def test_direction_bad_inputs(tmp_path):
    coords = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(ShapeError, match="9 given for 10 faces"):
        learn_direction(coords, list(range(9)))
    with pytest.raises(ParameterError, match="all equal"):
        learn_direction(coords, [1.0] * 10)
    with pytest.raises(ParameterError, match="two classes"):
        learn_direction(coords, list("aabbccddee"))
    for text in ("1", "0=+2", "1=", "a=1", "1=+inf", "1=2=3"):
        with pytest.raises(ParameterError, match="mode edit"):
            parse_mode_edit(text)
    assert parse_mode_edit("3=-0.5") == (2, -0.5)
    hostile = {
        "notjson.json": "{not json",
        "list.json": "[1, 2]",
        "format.json": json.dumps({"format": "other", "version": 1}),
        "version.json": json.dumps({"format": "aam-direction", "version": 99}),
        "missing.json": json.dumps({"format": "aam-direction", "version": 1, "space": "shape"}),
        "length.json": json.dumps({"format": "aam-direction", "version": 1, "space": "shape", "n_shape": 3,
                                   "vector": [1, 2]}),
        "nan.json": '{"format": "aam-direction", "version": 1, "space": "shape", "n_shape": 1, "vector": [NaN]}',
        "strings.json": json.dumps({"format": "aam-direction", "version": 1, "space": "shape", "n_shape": 1,
                                    "vector": ["1"]}),
        "space.json": json.dumps({"format": "aam-direction", "version": 1, "space": "pose", "n_shape": 1,
                                  "vector": [1]}),
        "deep.json": "[" * 200 + "]" * 200,
    }
    for name, text in hostile.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ModelFileError, match=name):
            load_direction(tmp_path / name)
    with pytest.raises(ModelFileError, match="no such file"):
        load_direction(tmp_path / "absent.json")
    d = Direction(np.ones(3), "shape", 3)
    with pytest.raises(ShapeError, match="made for 3 shape"):
        d.apply(np.zeros(4))


# -- identity vs expression ----------------------------------------------------
def _synthetic_people(n_persons, n_images, seed):
    """Shapes of synthetic persons, each in several expressions and slightly varied poses."""
    rng = np.random.default_rng(seed)
    shapes, persons = [], []
    for p in range(n_persons):
        who = sample_identity(rng)
        for _ in range(n_images):
            pose = Pose(angle=rng.normal(0, 5), scale=rng.uniform(90, 110), tx=128 + rng.normal(0, 5), ty=128)
            shapes.append(face_shape(who, sample_expression(rng), pose))
            persons.append(p)
    return shapes, np.array(persons)


def test_identity_factorisation_recognises_people():
    shapes, persons = _synthetic_people(40, 6, seed=1)
    sm = aam.ShapeModel.train(shapes[:150])                                  # persons 0-24
    coords = np.array([sm.project(s)[0] for s in shapes])
    train, test = persons < 25, persons >= 25
    model = IdentityModel.train(coords[train], persons[train])
    assert 1 <= model.n_expression < sm.n_modes and model.n_identity >= 1
    assert np.abs(model.identity @ model.expression.T).max() < 1e-9          # orthogonal bases
    ids = persons[test]
    first = np.r_[True, ids[1:] != ids[:-1]]
    gallery, probes = coords[test][first], coords[test][~first]
    rate = rank1_rate(model, gallery, ids[first], probes, ids[~first])
    flat = np.mean([ids[first][np.argmin(np.linalg.norm(gallery - p, axis=1))] == who
                    for p, who in zip(probes, ids[~first])])
    assert rate >= 0.6 and rate >= flat                                      # chance is 1 / 15
    # the expression coordinates of one person's images vary more than their identity ones
    one = coords[persons == 30]
    assert np.std(model.expression_coordinates(one), axis=0).mean() > np.std(
        model.identity_coordinates(one), axis=0).mean()
    mixed = model.transfer(one[0], one[1])
    assert np.allclose(model.identity_coordinates(mixed), model.identity_coordinates(one[0]))
    assert np.allclose(model.expression_coordinates(mixed), model.expression_coordinates(one[1]))
    film = model.animate(one[0], coords[persons == 31])
    assert film.shape == (6, coords.shape[1])
    assert np.allclose(model.identity_coordinates(film), model.identity_coordinates(one[0]))
    assert np.allclose(model.expression_coordinates(film), model.expression_coordinates(coords[persons == 31]))


def test_identity_bad_inputs():
    x = np.random.default_rng(0).normal(size=(6, 4))
    with pytest.raises(ParameterError, match="a single person"):
        IdentityModel.train(x, [7] * 6)
    with pytest.raises(ParameterError, match="no person has two images"):
        IdentityModel.train(x, range(6))
    with pytest.raises(ShapeError, match="5 labels for 6 images"):
        IdentityModel.train(x, [0, 0, 0, 1, 1])


# -- the model, the photo and the command line -----------------------------------
def test_edit_photo_with_texture(model, train):
    image, points = train[20]
    face = face_point(model, points, image)
    b = face.b + mode_direction(model, 0, space="texture").vector * 2
    edited, new_points = edit_photo(model, image, face, b=b)
    assert np.array_equal(new_points, face.points(model.shape_model))        # texture only: no move
    changed = np.abs(edited.astype(int) - image).max(axis=2) > 0
    hull = np.zeros(changed.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(np.round(points).astype(np.int32)), 1)
    assert changed.any() and not (changed & ~cv2.dilate(hull, np.ones((5, 5), np.uint8)).astype(bool)).any()
    igo = aam.AAM.train(train.images[:6], train.shapes[:6], detector=False, frame_pixels=300,
                        start_regression=False)
    with pytest.raises(ParameterError, match="intensity model"):
        edit_photo(igo, image, face_point(igo, points, image), b=face_point(igo, points, image).b + 1)


def test_space_commands(model, train, tmp_path, capsys):
    path = tmp_path / "model.npz"
    model.save(path)
    names = train.names[:4]
    a, b = (str(p) for p in train.image_paths[:2])
    box_a, box_b = (",".join(f"{v:.1f}" for v in aam.evaluation.bounding_box(s)) for s in train.shapes[:2])
    assert main(["morph", str(path), a, b, "--box-a", box_a, "--box-b", box_b, "--out", str(tmp_path / "m"),
                 "--frames", "3"]) == 0
    frames = [cv2.imread(str(tmp_path / "m" / f"frame_{i:03d}.png")) for i in range(3)]
    assert all(f is not None and f.shape == train.images[0].shape for f in frames)
    assert cv2.imread(str(tmp_path / "m" / "strip.png")).shape[1] > 2 * 240
    labels = {n: i % 2 for i, n in enumerate(train.names[:16])}
    (tmp_path / "labels.json").write_text(json.dumps(labels))
    assert main(["direction", str(path), str(SYNTHETIC / "train"), "--labels", str(tmp_path / "labels.json"),
                 "--out", str(tmp_path / "d.json")]) == 0
    assert load_direction(tmp_path / "d.json").n_shape == model.shape_model.n_modes
    out = tmp_path / "edited.png"
    assert main(["edit", str(path), a, "--box", box_a, "--mode", "1=+1.5", "--attribute",
                 f"{tmp_path / 'd.json'}=+1", "--out", str(out)]) == 0
    edited = cv2.imread(str(out))
    assert edited.shape == train.images[0].shape and not np.array_equal(edited, train.images[0])
    capsys.readouterr()
    assert main(["edit", str(path), a, "--box", box_a, "--mode", "one=+2", "--out", str(out)]) == 2
    assert "mode edit 'one=+2'" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"format": "aam-direction", "version": 1, "space": "shape", '
                                       '"n_shape": 2, "vector": [1, 2, 3]}')
    assert main(["edit", str(path), a, "--box", box_a, "--attribute", f"{tmp_path / 'bad.json'}=+1",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "expected 2 values" in err
    assert names
