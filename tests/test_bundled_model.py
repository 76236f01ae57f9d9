"""The bundled face68 model: loaded by name, accurate on real faces, usable from every entry point (issue 15)."""

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

import aam
from aam.cli import main
from aam.evaluation import normalised_error, read_boxes

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
LFPW_TEST = SHARED / "lfpw" / "testset"
needs_lfpw = pytest.mark.skipif(not LFPW_TEST.is_dir(), reason="needs ../shared/data")


@pytest.fixture(scope="module")
def face68():
    return aam.load_model("face68")


@pytest.fixture(scope="module")
def lfpw():
    return aam.load_dataset(LFPW_TEST, read_images=False)


def test_face68_loads_by_name_and_says_what_it_is(face68):
    assert "face68" in aam.loading.bundled_models()
    assert face68.kind == "AAM" and face68.n_points == 68
    bundled = face68.meta["bundled"]
    assert "non-commercial" in bundled["terms"]
    assert {s["folder"] for s in bundled["trained_on"]} == {"lfpw/trainset", "helen/trainset"}
    assert bundled["code_version"].startswith("aam ")
    assert face68.meta["box_init"]["detector_name"] == "blazeface"
    assert aam.loading.bundled_model_path("face68").stat().st_size < 15 * 2 ** 20
    # the shape prior's weight chosen on held-out training faces (tools/models/build_face68.py)
    assert {m: face68.fitter(method=m).settings.prior_weight for m in ("aic", "sic", "poic")} == \
        {"aic": 12.0, "sic": 12.0, "poic": 12.0}


def test_an_unknown_name_lists_the_bundled_models():
    with pytest.raises(aam.ModelFileError, match="face68"):
        aam.load_model("face86")


@needs_lfpw
def test_face68_fits_real_faces(face68, lfpw):
    boxes = read_boxes(SHARED / "boxes" / "lfpw_test_perturbed.json")
    picked = range(0, len(lfpw), 28)                       # 8 of the 224 test faces
    from_boxes = [normalised_error(face68.fit(lfpw.image(i), box=boxes[lfpw.names[i]]).points, lfpw.shapes[i])
                  for i in picked]
    detected = [normalised_error(face68.fit(lfpw.image(i)).points, lfpw.shapes[i]) for i in picked]
    assert np.mean(from_boxes) < 0.045
    assert np.mean(detected) < 0.045


@needs_lfpw
def test_facemark_and_cli_take_the_name(lfpw, tmp_path):
    image, truth = lfpw.image(3), lfpw.shapes[3]
    facemark = aam.createFacemarkAAM("face68")
    ok, landmarks = facemark.fit(image, aam.detect_faces(image))
    assert ok and normalised_error(landmarks[0][0].astype(np.float64), truth) < 0.06

    photo = tmp_path / "photo.jpg"
    cv2.imwrite(str(photo), image)
    assert main(["info", "face68"]) == 0
    out = tmp_path / "out"
    assert main(["fit", "face68", str(photo), "--out", str(out)]) == 0
    assert normalised_error(aam.read_pts(out / "photo_1.pts"), truth) < 0.06
    assert (out / "photo_fit.png").is_file()


def test_cli_track_takes_the_name(tmp_path):
    # a still real-looking face is not needed: the command runs the bundled model end to end
    video, _ = aam.synthetic.write_video(tmp_path / "faces.avi", aam.synthetic.make_video(8, seed=0))
    out = tmp_path / "tracks.csv"
    assert main(["track", "face68", str(video), "--out", str(out), "--quiet"]) == 0
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 8 and len(rows[1]) >= 3 + 2 * 68


def test_no_face_no_fit(face68, tmp_path, capsys):
    blank = np.full((240, 320, 3), 127, np.uint8)
    assert aam.detect_faces(blank).shape == (0, 4)
    with pytest.raises(aam.FitError, match="no face detected"):
        face68.fit(blank)
    cv2.imwrite(str(tmp_path / "wall.png"), blank)
    assert main(["fit", "face68", str(tmp_path / "wall.png"), "--out", str(tmp_path / "out")]) == 1
    assert "wall.png: no face detected" in capsys.readouterr().err
