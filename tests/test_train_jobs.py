"""AAM.train's per-image work on a process pool (jobs=): the same model, array for array, as in one process."""

import threading
import time

import cv2
import numpy as np
import pytest

import aam
import aam.training_passes
from aam.boxes import detector_relation
from aam.errors import ParameterError, ShapeError
from aam.evaluation import bounding_box
from aam.landmarks.dataset import evenly_spread


def _arrays(model, path):
    """Every array of the model's file, the metadata but its training time."""
    model.meta["training_seconds"] = 0.0
    model.save(path)
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


def _same(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k


@pytest.fixture(scope="module")
def small(train):
    return train.images[:24], train.shapes[:24]


@pytest.fixture(scope="module")
def one_process(small, tmp_path_factory):
    images, shapes = small
    model = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, jobs=1)
    assert model.meta["box_init"]["detector"] is not None         # the detector boxes are part of the test
    return _arrays(model, tmp_path_factory.mktemp("one") / "m.npz")


@pytest.mark.parametrize("jobs", [2, 0, aam.training_passes.REGRESSION_POOL_JOBS])   # here, one per core, there
def test_jobs_train_the_same_model(small, one_process, tmp_path, jobs):
    images, shapes = small
    model = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, jobs=jobs)
    _same(one_process, _arrays(model, tmp_path / "m.npz"))


@pytest.mark.parametrize("held_bytes, jobs", [(0, 1), (300_000, 1)])       # (on a pool, every view is made there)
def test_views_made_again_on_each_pass_give_the_same_model(small, one_process, tmp_path, monkeypatch, held_bytes,
                                                           jobs):
    images, shapes = small
    monkeypatch.setattr(aam.training_passes, "HELD_VIEW_BYTES", held_bytes)       # past the limit: _StartViews
    made = []
    iterate = aam.training_passes._StartViews.__iter__
    monkeypatch.setattr(aam.training_passes._StartViews, "__iter__", lambda self: made.append(len(self.held)) or iterate(self))
    model = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, jobs=jobs)
    assert made and 0 <= made[0] < 24 * 4 and (made[0] > 0) == (held_bytes > 0)   # none, or some views held
    _same(one_process, _arrays(model, tmp_path / "m.npz"))


def test_truths_read_a_block_at_a_time_give_the_same_model(small, tmp_path, monkeypatch):
    """The start regression reads its starts' truths by slicing, BATCH at a time (here 16 of 96, so the
    blocks cross images): the same model, array for array, as read one start at a time."""
    images, shapes = small
    monkeypatch.setattr(aam.start_regression, "BATCH", 16)
    sliced = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, detector=False)

    def one_at_a_time(shapes, n_samples, placed):         # iterated: no __getitem__
        return aam.training_passes._InViews([[s] * n_samples for s in shapes], placed)

    monkeypatch.setattr(aam.training_passes, "_TruthsInViews", one_at_a_time)
    iterated = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, detector=False)
    _same(_arrays(sliced, tmp_path / "a.npz"), _arrays(iterated, tmp_path / "b.npz"))


@pytest.mark.parametrize("jobs", [-1, 1.5, "2"])
def test_bad_jobs_refused_before_work(small, jobs):
    images, shapes = small
    with pytest.raises(ParameterError, match="jobs"):
        aam.AAM.train(images, shapes, jobs=jobs)


@pytest.mark.parametrize("jobs", [1, 2, aam.training_passes.REGRESSION_POOL_JOBS])    # inline, its thread, the pool
def test_detector_relation_learnt_on_evenly_spread_images(small, monkeypatch, jobs):
    images, shapes = small
    monkeypatch.setattr(aam.training_passes, "DETECTOR_IMAGES", 6)
    picks = evenly_spread(len(images), 6)
    seen, detect = [], aam.training_passes.detect_face_of
    monkeypatch.setattr(aam.training_passes, "detect_face_of",
                        lambda image, reference, **kw: seen.append(tuple(reference)) or detect(image, reference, **kw))
    model = aam.AAM.train(images, shapes, start_regression=False, jobs=jobs)
    if jobs < aam.training_passes.REGRESSION_POOL_JOBS:   # (a pool's workers detect with their own detect_face_of)
        assert seen == [tuple(bounding_box(shapes[i])) for i in picks]
    expected = detector_relation(model.shape_model.mean, [images[i] for i in picks], [shapes[i] for i in picks])
    assert model.meta["box_init"]["detector"] == expected
    every = detector_relation(model.shape_model.mean, images, shapes)
    assert expected != every and np.allclose(expected, every, rtol=0.05, atol=0.01)   # another sample, near


def test_a_training_that_fails_stops_its_detector_thread(small, monkeypatch):
    """When the training fails while the detector's thread goes through the images (here an image whose
    points all lie outside it), the error is the training's and the thread's pass ends at its next
    image, not after all of them (here 0.4 s each)."""
    images, shapes = small
    calls = []
    monkeypatch.setattr(aam.training_passes, "detect_face_of", lambda image, reference, **kw:
                        calls.append(time.sleep(0.4)) or tuple(reference))
    shapes = list(shapes)
    shapes[3] = shapes[3] + 10_000
    t0 = time.monotonic()
    with pytest.raises(ShapeError, match=r"shapes\[3\]: all points lie outside images\[3\]"):
        aam.AAM.train(images, shapes, jobs=2)
    while any(t.name.startswith("aam-detector") for t in threading.enumerate()) and time.monotonic() < t0 + 20:
        time.sleep(0.02)
    assert not [t.name for t in threading.enumerate() if t.name.startswith("aam-detector")]
    assert 1 <= len(calls) <= 3 and time.monotonic() - t0 < 0.4 * len(images) / 2


@pytest.mark.parametrize("jobs, thread", [(1, "MainThread"), (2, "aam-detector"), (None, "aam-detector")])
def test_one_job_is_one_core_and_two_put_the_detector_on_a_thread_of_its_own(small, monkeypatch, jobs, thread):
    """With one job the detector runs on the training's own thread, OpenCV on one thread: one core, as
    asked. With two (the default on 2 cores or more), on a thread of its own beside the images'."""
    images, shapes = small
    if jobs is None and aam.training_passes.default_jobs() == 1:
        thread = "MainThread"                                    # a machine of one core
    monkeypatch.setattr(aam.training_passes, "DETECTOR_IMAGES", 4)
    seen, detect = [], aam.training_passes.detect_face_of
    monkeypatch.setattr(aam.training_passes, "detect_face_of", lambda image, reference, **kw: seen.append(
        (threading.current_thread().name.split("_")[0], cv2.getNumThreads())) or detect(image, reference, **kw))
    before = cv2.getNumThreads()
    aam.AAM.train(images, shapes, start_regression=False, jobs=jobs)
    assert seen == [(thread, 1)] * 4
    assert cv2.getNumThreads() == before                    # restored after


@pytest.mark.parametrize("jobs", [1, 2])
def test_finer_levels_textures_learnt_on_a_thread_beside_the_regression(small, monkeypatch, jobs):
    """With two jobs the finer level's texture PCA runs on a thread of its own while the start regression
    (on the coarsest level) goes on; its error is the training's."""
    images, shapes = small
    learnt, learn = [], aam.training_passes._held_texture_model
    regression = aam.training_passes.train_start_regressor

    def recorded(textures):
        result = learn(textures)
        learnt.append((threading.current_thread().name.split("_")[0], result[0].texture_shape[0]))
        return result

    def regress(*args, **kw):
        learnt.append(("regression", None))
        return regression(*args, **kw)

    monkeypatch.setattr(aam.training_passes, "_held_texture_model", recorded)
    monkeypatch.setattr(aam.model, "train_start_regressor", regress)
    model = aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, detector=False, jobs=jobs)
    coarse, fine = (lv.texture.texture_shape[0] for lv in model.levels)
    where = dict((size, name) for name, size in learnt if size is not None)
    assert where == {coarse: "MainThread", fine: "MainThread" if jobs == 1 else "aam-texture-pca"}
    if jobs == 1:
        assert learnt[-1] == ("regression", None)            # all levels first, then the regression

    def failing(textures):
        if threading.current_thread().name.startswith("aam-texture-pca"):
            raise ShapeError("textures (normalised): no variation to model")
        return learn(textures)

    monkeypatch.setattr(aam.training_passes, "_held_texture_model", failing)
    if jobs == 2:
        with pytest.raises(ShapeError, match="no variation"):
            aam.AAM.train(images, shapes, start_regression={"n_samples": 4}, detector=False, jobs=jobs)


@pytest.mark.parametrize("jobs", [2, aam.training_passes.REGRESSION_POOL_JOBS])    # threads here, the pool
def test_textures_learnt_in_batches_give_the_same_model_whatever_the_jobs(small, tmp_path, monkeypatch, jobs):
    """Past HELD_TEXTURE_BYTES the textures are made again to be projected: on threads here below the
    pool's jobs, on the pool from them; the model is one job's, array for array."""
    images, shapes = small
    monkeypatch.setattr(aam.training_passes, "HELD_TEXTURE_BYTES", 0)
    monkeypatch.setattr(aam.training_passes, "TEXTURE_BATCH", 8)
    models = [aam.AAM.train(images, shapes, start_regression={"n_samples": 2}, detector=False, jobs=j)
              for j in (1, jobs)]
    _same(*(_arrays(m, tmp_path / f"{k}.npz") for k, m in enumerate(models)))
