"""Face detection (BlazeFace and Haar) and fits without a box (issue 15)."""

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

import aam
from aam.cli import main
from aam.detection import best_match, detect_faces
from aam.evaluation import bounding_box, normalised_error

ROOT = Path(__file__).resolve().parents[1]
SYNTHETIC = ROOT / "data" / "synthetic"
LFPW_TEST = ROOT.parent / "shared" / "data" / "lfpw" / "testset"


@pytest.fixture(scope="module")
def model():
    data = aam.load_dataset(SYNTHETIC / "train")
    return aam.AAM.train(data.images, data.shapes, contours=data.contours)


@pytest.fixture(scope="module")
def test_set():
    return aam.load_dataset(SYNTHETIC / "test")


def overlap(a, b):
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    return ix * iy / (a[2] * a[3] + b[2] * b[3] - ix * iy)


def test_blazeface_finds_every_synthetic_face(test_set):
    for detector in ("blazeface", "blazeface-front"):
        for image, truth in test_set:
            faces = detect_faces(image, detector=detector)
            assert faces.dtype == np.float64 and faces.shape[1] == 4
            assert best_match(faces, bounding_box(truth)) is not None, detector


@pytest.mark.skipif(not LFPW_TEST.is_dir(), reason="needs ../shared/data")
@pytest.mark.parametrize("detector", ["blazeface", "haar"])
def test_detectors_on_several_threads_at_once(test_set, detector):
    """Each thread has its own network (two threads on one OpenCV network failed an assertion)."""
    images = [test_set.images[i % 4] for i in range(16)]
    alone = [detect_faces(image, detector=detector) for image in images[:4]]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda image: detect_faces(image, detector=detector), images))
    for k, boxes in enumerate(together):
        assert np.array_equal(boxes, alone[k % 4])


def test_blazeface_on_real_faces_and_small_ones():
    data = aam.load_dataset(LFPW_TEST, read_images=False)
    found = small_found = 0
    rng = np.random.default_rng(3)
    n = 30
    for i in range(n):
        image, truth = data.image(i), data.shapes[i]
        box = bounding_box(truth)
        found += any(overlap(f, box) > 0.4 for f in detect_faces(image))
        # the same face shrunk to 60 pixels in a 1280 x 960 picture: the long-range network's work
        f = 60 / max(box[2], box[3])
        small = cv2.resize(image, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)[:960, :1280]
        canvas = np.full((960, 1280, 3), 100, np.uint8)
        x0, y0 = int(rng.integers(0, 1280 - small.shape[1])), int(rng.integers(0, 960 - small.shape[0]))
        canvas[y0:y0 + small.shape[0], x0:x0 + small.shape[1]] = small
        target = np.array([box[0] * f + x0, box[1] * f + y0, box[2] * f, box[3] * f])
        small_found += any(overlap(b, target) > 0.3 for b in detect_faces(canvas))
    assert found == n
    assert small_found >= 0.8 * n


def test_detector_inputs(test_set):
    image = test_set.images[0]
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    for variant in (gray, np.dstack([image, np.full(image.shape[:2], 255, np.uint8)]),
                    image.astype(np.uint16) * 257, image.astype(np.float32)):
        assert len(detect_faces(variant)) == 1
    assert detect_faces(np.zeros((1, 1), np.uint8)).shape == (0, 4)
    assert detect_faces(np.zeros((3, 4000, 3), np.uint8)).shape == (0, 4)
    with pytest.raises(aam.ImageError):
        detect_faces(np.zeros((0, 5), np.uint8))
    with pytest.raises(aam.ImageError):
        detect_faces("face.jpg")
    assert detect_faces(image, min_score=1.0).shape == (0, 4)


def test_fit_without_a_box_detects_the_face(model, test_set):
    assert model.meta["box_init"]["detector_name"] == "blazeface"
    errors = [normalised_error(model.fit(image).points, truth) for image, truth in test_set]
    assert np.mean(errors) < 0.03
    asm = aam.ASM.train(test_set.images, test_set.shapes)
    image, truth = test_set[0]
    assert normalised_error(asm.fit(image).points, truth) < 0.06
    with pytest.raises(aam.FitError, match="no face detected"):
        model.fit(np.full((200, 300, 3), 90, np.uint8))


def test_a_model_of_an_unknown_detector_is_refused(model, tmp_path):
    path = tmp_path / "model.npz"
    model.save(path)
    data = dict(np.load(path))
    import json
    meta = json.loads(str(data["__meta__"]))

    def find(node):
        if isinstance(node, dict):
            if "detector_name" in node:
                node["detector_name"] = "my-detector"
                return True
            return any(find(v) for v in node.values())
        return False

    assert find(meta)
    data["__meta__"] = np.array(json.dumps(meta))
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    with pytest.raises(aam.ModelFileError, match="detector_name"):
        aam.load_model(bad)


def test_cli_fit_without_a_box_fits_every_face(model, test_set, tmp_path):
    model_path = tmp_path / "model.npz"
    model.save(model_path)
    (a, ta), (b, tb) = test_set[0], test_set[1]
    canvas = np.full((300, 560, 3), 120, np.uint8)
    canvas[20:276, 10:266] = a
    canvas[30:286, 290:546] = b
    photo = tmp_path / "photos"
    photo.mkdir()
    cv2.imwrite(str(photo / "two.png"), canvas)
    cv2.imwrite(str(photo / "none.png"), np.full((200, 200, 3), 120, np.uint8))
    out = tmp_path / "out"
    assert main(["fit", str(model_path), str(photo), "--out", str(out), "--quiet"]) == 1     # one image failed
    names = sorted(os.listdir(out))
    assert names == ["report.jsonl", "two_1.pts", "two_2.pts", "two_fit.png"]
    names = names[1:]
    fitted = [aam.read_pts(out / n) for n in names[:2]]
    truths = [ta + [10, 20], tb + [290, 30]]
    for truth in truths:     # each face fitted once, whichever order the sizes give
        assert min(normalised_error(p, truth) for p in fitted) < 0.04
