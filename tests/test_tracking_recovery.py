"""Tracking that knows when it is wrong (issue 19): honest states, recovery after cuts and occlusion,
per-point confidence, the CSV's confidence columns. Small synthetic videos with exact landmarks."""

import numpy as np
import pytest

import aam
from aam.evaluation import bounding_box, normalised_error
from aam.synthetic import make_dataset, make_video
from aam.synthetic.faces import face_shape, turn_points
from aam.tracking import Tracker, calibrate_tracking, read_track_csv, track_video

SIZE = (160, 120)
BAD = 0.08


@pytest.fixture(scope="module")
def model():
    images, shapes = make_dataset(40, seed=1, image_size=SIZE)
    m = aam.AAM.train(images, shapes, detector=True)
    calibrate_tracking(m, images, shapes, n_images=40)      # on the training faces, as the face model is
    return m


def _track(tracker, video):
    tracker.start(box=bounding_box(video.points[0]))
    results = [tracker.update(f) for f in video.frames]
    errors = np.array([normalised_error(r.points, video.points[i]) if r.points is not None and video.face_present[i]
                       else np.nan for i, r in enumerate(results)])
    return results, errors


def test_calibration_measures_doubt_level(model):
    entry = model.meta["tracking"]["calibrations"][0]
    assert 0.5 < entry["quality_doubt"] < 1.0
    assert entry["n_bad_fits"] > 5 and entry["bad_caught"] > 0.8      # wrong fits fall below the doubt level
    assert entry["quality_error_spearman"] < -0.5
    assert len(entry["point_typical"]) == 68
    assert np.all(np.array(entry["point_typical"]) < np.array(entry["point_unrelated"]))


@pytest.mark.parametrize("method", ["poic", "aic"])
def test_cuts_never_tracking_when_wrong_and_recovered(model, method):
    video = make_video(36, seed=4, image_size=SIZE, jump_at=(12, 24), no_face=((18, 21),))
    results, errors = _track(Tracker(model, method=method), video)
    states = [r.state for r in results]
    for i, r in enumerate(results):
        wrong = not video.face_present[i] or (r.points is not None and errors[i] > BAD)
        assert not (wrong and r.state == "tracking"), (i, r.state, errors[i])
    assert all(states[i] == "lost" for i in range(18, 21))
    for event in (12, 21, 24):          # back on the face within 3 frames of each cut and of the gap
        assert any(results[i].points is not None and errors[i] < 0.03 for i in range(event, event + 3)), \
            (event, states[event:event + 3], errors[event:event + 3])
    face = np.isfinite(errors)
    assert np.nanmedian(errors) < 0.02 and np.nanpercentile(errors[face], 90) < 0.04


def test_without_recovery_states_stay_honest(model):
    video = make_video(20, seed=4, image_size=SIZE, jump_at=(10,), no_face=())
    tracker = Tracker(model, recover=False, detector=lambda frame: [])        # no way back after the cut
    results, errors = _track(tracker, video)
    assert all(r.state == "tracking" for r in results[1:10])
    after = results[10:]
    assert all(r.state in ("uncertain", "lost") for r in after)
    assert any(r.state == "lost" for r in after)       # an uncertain segment ends within max_uncertain frames
    run = max(len(s) for s in "".join("u" if r.state == "uncertain" else " " for r in after).split(" "))
    assert run <= tracker.max_uncertain


def test_occluding_hand_confidence_and_recovery(model):
    video = make_video(40, seed=6, image_size=SIZE, jump_at=(), no_face=(), occlusion=((10, 26),))
    results, errors = _track(Tracker(model), video)
    occ, vis = [], []
    for i, r in enumerate(results):
        hidden = video.occluded[i]
        if r.points is not None and hidden.sum() >= 6:
            c = r.confidence
            occ.append(c[hidden].mean())
            vis.append(c[~hidden].mean())
    assert len(occ) >= 4
    assert np.mean(occ) < np.mean(vis) - 0.25, (np.mean(occ), np.mean(vis))
    for i, r in enumerate(results):
        if r.points is not None and errors[i] > BAD:
            assert r.state != "tracking", (i, errors[i])
    tail = [i for i in range(28, 40) if results[i].state == "tracking" and errors[i] < 0.03]
    assert len(tail) >= 10                     # tracking well again soon after the hand has gone
    assert results[0].confidence.shape == (68,)


def test_head_turn_and_fast_motion_bounds(model):
    video = make_video(40, seed=3, image_size=SIZE, jump_at=(), no_face=(), head_turn=20.0, fast_motion=((24, 32),))
    results, errors = _track(Tracker(model), video)
    for i, r in enumerate(results):
        if r.points is not None and errors[i] > BAD:
            assert r.state != "tracking"
    assert np.nanmedian(errors) < 0.05         # a frontal model on a turned head: 0.04 at 20 degrees
    assert sum(r.points is not None for r in results) >= 32


def test_turn_points_and_occlusion_truth():
    p = face_shape()
    q = turn_points(p, 25.0)
    assert np.array_equal(q[:, 1], p[:, 1]) and not np.allclose(q[:, 0], p[:, 0])
    assert np.array_equal(turn_points(p, 0.0), p)
    video = make_video(12, seed=1, image_size=SIZE, jump_at=(), no_face=(), occlusion=((2, 10),))
    assert not video.occluded[:2].any() and not video.occluded[10:].any()
    assert video.occluded[5:7].any()
    # the hand changes the pixels it covers, not the landmarks
    plain = make_video(12, seed=1, image_size=SIZE, jump_at=(), no_face=())
    assert np.array_equal(video.points, plain.points)
    assert np.abs(video.frames[6].astype(int) - plain.frames[6].astype(int)).max() > 40
    assert np.array_equal(video.frames[0], plain.frames[0])


def test_csv_confidence_round_trip(model, tmp_path):
    video = make_video(10, seed=2, image_size=SIZE, jump_at=(), no_face=((6, 8),))
    path, _ = aam.synthetic.write_video(tmp_path / "clip.avi", video)
    seen = []
    track_video(model, path, out_csv=tmp_path / "t.csv", box=bounding_box(video.points[0]), progress=False,
                confidence=True, on_frame=lambda frame, r: seen.append(r))
    track = read_track_csv(tmp_path / "t.csv")
    assert track["states"] == [r.state for r in seen]
    for i, r in enumerate(seen):
        if r.points is None:
            assert np.isnan(track["points"][i]).all() and np.isnan(track["confidence"][i]).all()
        else:
            assert np.abs(track["points"][i] - r.points).max() <= 5e-4
            assert np.abs(track["confidence"][i] - r.confidence).max() <= 5e-4
    track_video(model, path, out_csv=tmp_path / "plain.csv", box=bounding_box(video.points[0]), progress=False)
    plain = read_track_csv(tmp_path / "plain.csv")
    assert plain["confidence"] is None and np.allclose(plain["points"], track["points"], equal_nan=True)


def test_bad_csv_and_options_are_named(model, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,state\n0,tracking\n")
    with pytest.raises(aam.ParameterError, match="bad.csv"):
        read_track_csv(bad)
    with pytest.raises(aam.ParameterError, match="max_uncertain"):
        Tracker(model, max_uncertain=0)
    with pytest.raises(aam.ParameterError, match="recover"):
        Tracker(model, recover="maybe")
