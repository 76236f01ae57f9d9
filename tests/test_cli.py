import json

import pytest

import aam
from aam.cli import main
from conftest import SYNTHETIC


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "model.npz"
    assert main(["train", str(SYNTHETIC / "train"), "--out", str(path), "--quiet"]) == 0
    return path


def test_train_and_info(model_path, capsys):
    assert main(["info", str(model_path)]) == 0
    out = capsys.readouterr().out
    assert "68 points" in out and "shape model" in out and "scale 1" in out
    assert "start regression: 3 stages" in out


def test_fit_writes_pts_and_overlay(model_path, tmp_path, capsys):
    truth = aam.read_pts(SYNTHETIC / "test" / "face_0000.pts")
    x, y = truth.min(axis=0)
    w, h = truth.max(axis=0) - truth.min(axis=0)
    out = tmp_path / "fit"
    assert main(["fit", str(model_path), str(SYNTHETIC / "test" / "face_0000.jpg"), "--box",
                 f"{x:.1f},{y:.1f},{w:.1f},{h:.1f}", "--out", str(out), "--quiet"]) == 0
    points = aam.read_pts(out / "face_0000.pts")
    assert aam.evaluation.normalised_error(points, truth) < 0.03
    assert (out / "face_0000_fit.png").stat().st_size > 1000


def test_fit_takes_the_prior_weight(model_path, tmp_path, capsys):
    # --prior-weight reaches the fit: a huge one gives the posed mean shape's neighbourhood, the default another fit
    truth = aam.read_pts(SYNTHETIC / "test" / "face_0001.pts")
    x, y = truth.min(axis=0)
    w, h = truth.max(axis=0) - truth.min(axis=0)
    common = ["fit", str(model_path), str(SYNTHETIC / "test" / "face_0001.jpg"), "--box",
              f"{x:.1f},{y:.1f},{w:.1f},{h:.1f}", "--quiet"]
    model = aam.load_model(model_path)
    for weight, out in ((None, tmp_path / "default"), ("1e6", tmp_path / "heavy")):
        assert main(common + ["--out", str(out)] + (["--prior-weight", weight] if weight else [])) == 0
    default, heavy = (aam.read_pts(tmp_path / f / "face_0001.pts") for f in ("default", "heavy"))
    assert not (default == heavy).all()
    c_default, c_heavy = (model.shape_model.project(p)[0] for p in (default, heavy))
    assert (c_heavy ** 2).sum() < 0.1 * (c_default ** 2).sum()
    capsys.readouterr()
    for bad in ("-1", "nan", "x", "1e9"):
        with pytest.raises(SystemExit):
            main(common + ["--out", str(tmp_path / "bad"), "--prior-weight", bad])
        assert "--prior-weight" in capsys.readouterr().err


def test_eval_prints_table_and_writes_ced(model_path, tmp_path, capsys):
    js, ced = tmp_path / "e.json", tmp_path / "ced.png"
    assert main(["eval", str(model_path), str(SYNTHETIC / "test"), "--perturb", "0.1", "0.05", "--seed", "3",
                 "--json", str(js), "--ced", str(ced), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| aic |" in out and "start (no fitting)" in out
    report = json.loads(js.read_text())
    assert report["summary"]["n"] == 20 and report["summary"]["mean"] < report["start"]["mean"]
    assert ced.read_bytes()[:4] == b"\x89PNG"


def test_errors_are_reported_not_raised(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.npz")]) == 2
    assert "no such model file" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "a.png").write_bytes(b"not a png")
    assert main(["train", str(tmp_path / "bad"), "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a.png" in err[0]            # a dataset's problems on one line


def test_synth_writes_a_dataset(tmp_path):
    assert main(["synth", str(tmp_path / "s"), "--n", "3", "--seed", "5", "--quiet"]) == 0
    data = aam.load_dataset(tmp_path / "s")
    assert len(data) == 3 and data.n_points == 68


def test_asm_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "asm.npz"
    assert main(["train", str(SYNTHETIC / "train"), "--asm", "--out", str(path), "--quiet"]) == 0
    assert isinstance(aam.load_model(path), aam.ASM)
    assert main(["info", str(path)]) == 0
    assert "ASM: 68 points" in capsys.readouterr().out
    assert main(["eval", str(path), str(SYNTHETIC / "test"), "--perturb", "0.1", "0.05",
                 "--ced", str(tmp_path / "c.png"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| asm |" in out
    model_path = tmp_path / "aam.npz"
    assert main(["train", str(SYNTHETIC / "train"), "--out", str(model_path), "--quiet"]) == 0
    assert main(["eval", str(model_path), str(SYNTHETIC / "test"), "--method", "asm", "--quiet"]) == 2
    assert "needs an ASM model" in capsys.readouterr().err


def test_facemark_adapter_drives_an_asm():
    train = aam.load_dataset(SYNTHETIC / "train")
    asm = aam.ASM.train(train.images, train.shapes, contours=train.contours)
    image, truth = aam.load_dataset(SYNTHETIC / "test")[0]
    ok, landmarks = aam.createFacemarkAAM(asm).fit(image, [aam.evaluation.bounding_box(truth)])
    assert ok and landmarks[0].shape == (1, 68, 2)
    assert aam.evaluation.normalised_error(landmarks[0][0], truth) < 0.05


def test_track_writes_one_csv_row_per_frame(model_path, tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    video = aam.synthetic.make_video(n_frames=12, seed=2, image_size=(256, 256), jump_at=(), no_face=())
    import cv2

    for i, frame in enumerate(video.frames):
        cv2.imwrite(str(frames / f"f{i:03d}.png"), frame)
    (frames / "f005.png").write_bytes(b"broken")                     # a frame that cannot be decoded
    out = tmp_path / "t.csv"
    assert main(["track", str(model_path), str(frames), "--out", str(out), "--quiet"]) == 0
    rows = out.read_text().strip().splitlines()
    assert rows[0].startswith("frame,state,quality,x0,y0") and len(rows) == 13
    assert rows[6].split(",")[1] == "missing"
    assert "12 frames" in capsys.readouterr().out


def test_train_can_calibrate_tracking(tmp_path):
    path = tmp_path / "tracked.npz"
    assert main(["train", str(SYNTHETIC / "train"), "--out", str(path), "--tracking", "--quiet"]) == 0
    thresholds = aam.load_model(path).meta["tracking"]
    assert thresholds                      # calibrated thresholds travel with the model file


def test_train_on_two_jobs_writes_the_same_model(model_path, tmp_path):
    import numpy as np

    path = tmp_path / "jobs2.npz"
    assert main(["train", str(SYNTHETIC / "train"), "--out", str(path), "--jobs", "2", "--quiet"]) == 0
    with np.load(model_path) as one, np.load(path) as two:
        assert sorted(one.files) == sorted(two.files)
        for k in one.files:
            if k != "__meta__":            # the metadata holds the training time
                assert np.array_equal(one[k], two[k]), k
    a, b = (aam.load_model(p).meta for p in (model_path, path))
    assert {**a, "training_seconds": 0} == {**b, "training_seconds": 0}
