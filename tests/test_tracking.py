"""Tracking on synthetic video with exact ground truth, the state machine, video input and the CSV."""

import csv

import cv2
import numpy as np
import pytest

import aam
from aam.evaluation import bounding_box, normalised_error
from aam.synthetic import make_dataset, make_video
from aam.tracking import (LandmarkSmoother, OneEuroFilter, Tracker, VideoError, calibrate_tracking, csv_header,
                          open_video, predict_shape, track_video)

SIZE = (320, 240)


@pytest.fixture(scope="module")
def model():
    images, shapes = make_dataset(60, seed=1, image_size=SIZE)
    m = aam.AAM.train(images, shapes, detector=True)
    held_out = make_dataset(30, seed=7, image_size=SIZE)
    calibrate_tracking(m, *held_out)
    return m


@pytest.fixture(scope="module")
def video():
    # defaults: a jump at frame 150, no face on frames 220-229
    return make_video(300, seed=0, image_size=SIZE)


def _errors(results, video):
    return np.array([normalised_error(r.points, video.points[i]) if r.points is not None and video.face_present[i]
                     else np.nan for i, r in enumerate(results)])


@pytest.mark.parametrize("smoothing", [None, "one_euro"])
def test_synthetic_video(model, video, smoothing):
    tracker = Tracker(model, smoothing=smoothing)
    assert tracker.thresholds["source"] == "calibrated"
    results = [tracker.update(f) for f in video.frames]
    states = [r.state for r in results]
    errors = _errors(results, video)
    (jump,), ((a, b),) = video.jump_at, video.no_face
    assert states[0] == "reacquired"
    # lost exactly where there is no face (and points withheld there)
    assert all(states[i] == "lost" and results[i].points is None for i in range(a, b))
    # re-acquired within 5 frames after the jump and after the gap, tracked everywhere else
    for event in (jump, b):
        ok = [i for i in range(event, event + 5) if results[i].points is not None and errors[i] < 0.03]
        assert ok, f"not re-acquired within 5 frames of {event}: {states[event:event + 5]}"
    near_events = set(range(jump, jump + 5)) | set(range(a, b + 5))
    for i in range(len(states)):
        if i not in near_events:
            assert states[i] in ("tracking", "reacquired"), (i, states[i], results[i].residual)
    assert np.nanmean(errors) < 0.015
    assert np.nanmax(errors) < 0.04
    # no drift: the last 50 face frames are not worse than the first 50
    face = np.flatnonzero(np.isfinite(errors))
    assert np.mean(errors[face[-50:]]) <= np.mean(errors[face[:50]]) + 0.004
    q = np.array([r.quality for r in results if r.points is not None])
    assert np.all((q >= 0) & (q <= 1)) and np.median(q) > 0.5


def test_default_thresholds_track_without_calibration(model, video):
    meta = {k: v for k, v in model.meta.items() if k != "tracking"}
    tracker = Tracker(aam.AAM(model.shape_model, model.levels, model.features, meta))
    assert tracker.thresholds["source"] == "default"
    results = [tracker.update(f) for f in video.frames[:60]] + [tracker.update(f) for f in video.frames[218:226]]
    assert all(r.state in ("tracking", "reacquired") for r in results[:60])
    assert np.nanmean(_errors(results[:60], video)) < 0.02
    assert all(r.state == "lost" for r in results[62:])      # frames 220-225: no face


def test_state_machine_with_fake_detector(model):
    clip = make_video(40, seed=3, image_size=SIZE, jump_at=(), no_face=(20, 25))
    calls = []
    allowed = set(range(0, 20)) | set(range(27, 40))
    false_box = np.array([[5.0, 5.0, 60.0, 60.0]])          # clutter in a corner: must not pass verification

    tracker = Tracker(model, detector=lambda f: np.zeros((0, 4)), box_kind="landmarks", reacquire_starts=15)
    states = []
    for i, frame in enumerate(clip.frames):
        def detect(f, i=i):
            calls.append(i)
            if i in allowed and clip.face_present[i]:
                return bounding_box(clip.points[i])[None]
            return false_box
        tracker.detector = detect
        states.append(tracker.update(frame).state)
    assert states[0] == "reacquired"
    assert states[1:20] == ["tracking"] * 19
    assert states[20:27] == ["lost"] * 7            # no face, then a face the detector misses
    assert states[27] == "reacquired"
    assert states[28:] == ["tracking"] * 12
    assert calls[0] == 0 and set(range(20, 28)) <= set(calls)   # detector asked on every lost frame
    assert 5 not in calls                                        # and not while tracking


def test_start_from_box_and_shape(model, video):
    tracker = Tracker(model, detector=lambda f: np.zeros((0, 4)))
    r = tracker.start(video.frames[0], box=bounding_box(video.points[0]))
    assert r.state == "reacquired" and normalised_error(r.points, video.points[0]) < 0.03
    r = tracker.update(video.frames[1])
    assert r.state == "tracking" and r.frame_index == 1
    tracker.start(shape=video.points[5] + 2.0)
    r = tracker.update(video.frames[5])
    assert r.frame_index == 0 and r.points is not None and normalised_error(r.points, video.points[5]) < 0.03
    tracker.reset()
    assert tracker.update(video.frames[6]).state == "lost"      # the detector finds nothing


def test_decode_failure_in_folder(model, video, tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(12):
        cv2.imwrite(str(folder / f"frame_{i}.png"), video.frames[i])
    (folder / "frame_6.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not an image")
    (folder / "notes.txt").write_text("not a frame")
    out = tmp_path / "track.csv"
    summary = track_video(model, folder, out_csv=out, pts_dir=tmp_path / "pts", overlay=tmp_path / "ov.avi",
                          progress=False)
    assert summary["frames"] == 12 and summary["missing"] == 1 and summary["lost"] == 0
    assert summary["expected_frames"] is None and summary["ended_early"] is False
    rows = list(csv.reader(out.open()))
    assert rows[0] == csv_header(68)
    assert len(rows) == 13
    assert rows[7][:2] == ["6", "missing"] and all(v == "" for v in rows[7][2:])
    assert all(r[1] == "tracking" for r in rows[8:])      # frame_10 sorts after frame_9, tracking goes on
    pts = sorted(p.name for p in (tmp_path / "pts").iterdir())
    assert len(pts) == 11 and "000006.pts" not in pts
    np.testing.assert_allclose(aam.read_pts(tmp_path / "pts" / "000011.pts"),
                               np.array(rows[12][3:], float).reshape(68, 2), atol=1e-3)
    cap = cv2.VideoCapture(str(tmp_path / "ov.avi"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 12
    cap.release()


def test_csv_format_on_video_file(model, video, tmp_path):
    path = tmp_path / "clip.avi"
    aam.synthetic.write_video(path, make_video(30, seed=0, image_size=SIZE, jump_at=(), no_face=(10, 14)))
    out = tmp_path / "clip.csv"
    summary = track_video(model, path, out_csv=out, progress=False)
    rows = list(csv.reader(out.open()))
    assert rows[0][:5] == ["frame", "state", "quality", "x0", "y0"] and rows[0][-1] == "y67"
    assert len(rows) == 31 and [int(r[0]) for r in rows[1:]] == list(range(30))
    for r in rows[1:]:
        assert len(r) == 3 + 136
        if r[1] == "lost":
            assert all(v == "" for v in r[3:])
        else:
            assert all(v != "" for v in r[2:]) and 0 <= float(r[2]) <= 1
    assert [r[1] for r in rows[11:15]] == ["lost"] * 4
    assert summary["lost"] == 4 and summary["fps"] > 0 and summary["fps_tracking"] > 0
    assert summary["expected_frames"] == 30 and summary["ended_early"] is False


def test_no_face_video_is_all_lost(model, tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "noise.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, SIZE, True)
    for _ in range(15):
        writer.write(rng.integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8))
    writer.release()
    out = tmp_path / "noise.csv"
    summary = track_video(model, path, out_csv=out, progress=False)
    assert summary["frames"] == 15 and summary["lost"] == 15 and summary["lost_fraction"] == 1.0
    rows = list(csv.reader(out.open()))
    assert all(r[1] == "lost" for r in rows[1:])
    # a detector that always "finds" a face in noise must not make it tracked
    tracker = Tracker(model, detector=lambda f: np.array([[100.0, 60.0, 110.0, 110.0]]))
    assert all(tracker.update(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)).state == "lost"
               for _ in range(3))


def test_empty_sources_raise(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(VideoError, match="empty"):
        open_video(empty)
    (empty / "readme.txt").write_text("x")
    with pytest.raises(aam.AAMError, match="no image files"):
        open_video(empty)
    blank = tmp_path / "blank.mp4"
    blank.write_bytes(b"")
    with pytest.raises(ValueError, match="blank.mp4"):
        open_video(blank)
    garbage = tmp_path / "garbage.avi"
    garbage.write_bytes(b"RIFF0000AVI garbage" * 10)
    with pytest.raises(VideoError, match="garbage.avi"):
        open_video(garbage)
    with pytest.raises(VideoError, match="no such"):
        open_video(tmp_path / "absent.mp4")
    assert issubclass(VideoError, aam.AAMError) and issubclass(VideoError, ValueError)


def test_folder_natural_order(tmp_path):
    for i in (10, 2, 1):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((8, 8, 3), i, np.uint8))
    reader = open_video(tmp_path)
    assert len(reader) == 3 and [int(f[0, 0, 0]) for f in reader] == [1, 2, 10]


def test_filters_and_prediction():
    rng = np.random.default_rng(0)
    base = rng.uniform(0, 100, (68, 2))
    f = OneEuroFilter(25.0, min_cutoff=1.0, beta=0.0)
    noisy = [f(base + rng.normal(0, 1.0, base.shape)) for _ in range(100)]
    assert np.std(np.array(noisy[50:]) - base) < 0.5
    s = LandmarkSmoother()
    out = [s(base + [3.0 * t, 0.0] + rng.normal(0, 0.5, base.shape)) for t in range(60)]
    # fast translation passes with little lag (the pose filter follows it)
    assert abs(np.mean(out[-1][:, 0] - (base[:, 0] + 3.0 * 59))) < 1.5
    moved = predict_shape(base + [2.0, 1.0], base)
    np.testing.assert_allclose(moved, base + [4.0, 2.0], atol=1e-9)


def test_calibration_is_saved_with_the_model(model, tmp_path):
    path = tmp_path / "m.npz"
    model.save(path)
    loaded = aam.load_model(path)
    assert Tracker(loaded).thresholds["source"] == "calibrated"
    assert Tracker(loaded, method="aic").thresholds["source"] == "default"   # calibrated for poic only


def test_a_calibration_is_for_its_prior_weight(model, tmp_path):
    # the thresholds hold for the fits they were measured on: another shape-prior weight is another
    # calibration; one stored before fits had a weight (no "prior_weight" in its config) was weight 1's
    path = tmp_path / "m.npz"
    model.save(path)
    loaded = aam.load_model(path)
    entry = next(e for e in loaded.meta["tracking"]["calibrations"] if e["config"]["method"] == "poic")
    assert entry["config"]["prior_weight"] == Tracker(loaded).track_fitter.settings.prior_weight
    loaded.meta["fit_defaults"] = {"prior_weight": {"poic": 3.0}}
    assert Tracker(loaded).thresholds["source"] == "default"
    old = {k: v for k, v in entry["config"].items() if k != "prior_weight"}
    loaded.meta["tracking"]["calibrations"] = [{**entry, "config": old}]
    assert Tracker(loaded).thresholds["source"] == "default"               # weight 1's, not 3's
    loaded.meta["fit_defaults"] = {"prior_weight": {"poic": 1.0}}
    assert Tracker(loaded).thresholds["source"] == "calibrated"


def test_bad_arguments(model):
    with pytest.raises(ValueError, match="method"):
        Tracker(model, method="nope")
    with pytest.raises(ValueError, match="smoothing"):
        Tracker(model, smoothing="kalman")
    with pytest.raises(ValueError, match="detector"):
        Tracker(model, detector=42)
    with pytest.raises(ValueError, match="levels"):
        Tracker(model, levels=7)
    with pytest.raises(ValueError, match="criteria"):
        Tracker(model, criteria=(1, 2))


def test_asm_can_be_tracked(video):
    images, shapes = make_dataset(40, seed=1, image_size=SIZE)
    asm = aam.ASM.train(images, shapes)
    calibrate_tracking(asm, *make_dataset(20, seed=7, image_size=SIZE))
    tracker = Tracker(asm)
    assert tracker.thresholds["source"] == "calibrated"
    results = [tracker.update(f) for f in video.frames[:30]] + [tracker.update(f) for f in video.frames[219:224]]
    assert all(r.points is not None for r in results[:31])
    assert np.nanmean(_errors(results[:30], video)) < 0.02
    assert all(r.state == "lost" for r in results[31:])
