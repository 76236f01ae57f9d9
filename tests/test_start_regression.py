"""The learned start (aam.start_regression): what it does to box starts, its file, its errors."""

import cv2
import numpy as np
import pytest

import aam
from aam.evaluation import perturbed_box
from aam.model_file import read_model_file, write_model_file

NO_ITERATIONS = (cv2.TERM_CRITERIA_COUNT, 0, 0.1)


@pytest.fixture(scope="module")
def model(train):
    return aam.AAM.train(train.images, train.shapes, contours=train.contours, detector=False)


def start_errors(model, data, seed=0, **options):
    rng = np.random.default_rng(seed)
    return np.array([model.fit(image, box=perturbed_box(truth, rng, 0.15, 0.075), keep_history=False,
                               **options).error(truth) for image, truth in data])


def test_regression_brings_box_starts_into_range(model, test_set):
    """With no iterations, a fit returns the start: the regressed start is far closer to the truth."""
    before = start_errors(model, test_set, criteria=NO_ITERATIONS, regress=False, n_starts=1)
    after = start_errors(model, test_set, criteria=NO_ITERATIONS)
    assert before.mean() > 0.05
    assert after.mean() < 0.5 * before.mean(), (before.mean(), after.mean())
    fitted = start_errors(model, test_set)
    assert fitted.mean() < 0.02, fitted.mean()


def test_regressed_single_start_matches_the_search(model, test_set):
    """One regressed start fits as well as the 45-start search, every method."""
    for method in ("poic", "aic"):
        regressed = start_errors(model, test_set, seed=1, method=method)
        searched = start_errors(model, test_set, seed=1, method=method, regress=False)
        assert regressed.mean() < searched.mean() + 0.005, (method, regressed.mean(), searched.mean())


def test_history_records_the_regressed_start(model, test_set):
    image, truth = test_set[0]
    box = perturbed_box(truth, np.random.default_rng(2))
    one_scale = {"start_scales": (1.0,)}       # (of two box scales, a fit without iterations may keep the other)
    result = model.fit(image, box=box, **one_scale)
    assert result.regressed and len(result.history) == 2 + sum(result.n_iter)
    moved = model.fit(image, box=box, criteria=NO_ITERATIONS, **one_scale)
    # a fit without iterations ends there, up to the finest level's projection onto its shape modes
    np.testing.assert_allclose(result.history[1], moved.points, atol=0.1)
    two = model.fit(image, box=box)            # the default, two scales: the history starts at the winner's
    assert two.regressed and len(two.history) == 2 + sum(two.n_iter)
    assert np.abs(result.history[1] - result.history[0]).max() > 1.0
    plain = model.fit(image, box=box, regress=False)
    assert not plain.regressed and len(plain.history) == 1 + sum(plain.n_iter)


def test_regressor_round_trips_and_old_files_still_fit(model, test_set, tmp_path):
    image, truth = test_set[1]
    box = perturbed_box(truth, np.random.default_rng(3))
    model.save(tmp_path / "m.npz")
    loaded = aam.load_model(tmp_path / "m.npz")
    assert loaded.start_regressor.n_stages == model.start_regressor.n_stages
    np.testing.assert_array_equal(loaded.fit(image, box=box).points, model.fit(image, box=box).points)
    # a file written before the start regression existed: no stages, no metadata
    meta, arrays = read_model_file(tmp_path / "m.npz")
    old = {k: v for k, v in arrays.items() if not k.startswith("start_")}
    write_model_file(tmp_path / "old.npz", "AAM", {k: v for k, v in meta.items()
                     if k not in ("format", "version", "kind", "start_regression")}, old)
    older = aam.load_model(tmp_path / "old.npz")
    assert older.start_regressor is None
    result = older.fit(image, box=box)
    assert not result.regressed and result.error(truth) < 0.05
    with pytest.raises(aam.AAMError, match="no start regression"):
        older.fit(image, box=box, regress=True)


@pytest.mark.parametrize("edit, message", [
    (lambda meta, arrays: arrays.update(start_stage1=arrays["start_stage1"][:, :10]), "stage 1 has shape"),
    (lambda meta, arrays: arrays["start_stage0"].__setitem__((0, 0), np.nan), "non-finite"),
    (lambda meta, arrays: arrays.pop("start_stage2"), "stage 2 is missing"),
    (lambda meta, arrays: meta["start_regression"].update(n_shape=999), "999 shape modes"),
])
def test_bad_regressor_in_a_file_is_refused(model, tmp_path, edit, message):
    model.save(tmp_path / "m.npz")
    meta, arrays = read_model_file(tmp_path / "m.npz")
    arrays = {k: v.copy() for k, v in arrays.items()}
    edit(meta, arrays)
    write_model_file(tmp_path / "bad.npz", "AAM", {k: v for k, v in meta.items()
                     if k not in ("format", "version", "kind")}, arrays)
    with pytest.raises(aam.ModelFileError, match=f"bad.npz.*{message}"):
        aam.load_model(tmp_path / "bad.npz")


def test_training_options(train):
    images, shapes = train.images[:12], train.shapes[:12]
    with pytest.raises(ValueError, match="unknown option.*bogus"):
        aam.AAM.train(images, shapes, start_regression={"bogus": 1})
    with pytest.raises(ValueError, match="n_stages must be >= 1"):
        aam.AAM.train(images, shapes, start_regression={"n_stages": 0})
    with pytest.raises(ValueError, match="expected True, False or a dict"):
        aam.AAM.train(images, shapes, start_regression="yes")
    plain = aam.AAM.train(images, shapes, detector=False, start_regression=False)
    assert plain.start_regressor is None
    two = aam.AAM.train(images, shapes, detector=False, start_regression={"n_stages": 2, "n_samples": 4})
    assert two.start_regressor.n_stages == 2
