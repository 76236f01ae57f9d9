"""The model figures: files written, and the plotted quantities mean what they say."""

import cv2
import numpy as np
import pytest

import aam
from aam import figures

from conftest import SYNTHETIC

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def data():
    return aam.load_dataset(SYNTHETIC / "train"), aam.load_dataset(SYNTHETIC / "test")


@pytest.fixture(scope="module")
def model(data):
    train, _ = data
    return aam.AAM.train(train.images, train.shapes, contours=train.contours, scales=(0.5, 1.0),
                         frame_pixels=4000, detector=False, features="intensity")


def _check_png(path, min_size=(300, 200)):
    with open(path, "rb") as f:
        head = f.read(8)
    assert head == PNG_MAGIC
    img = cv2.imread(str(path))
    assert img is not None
    h, w = img.shape[:2]
    assert w >= min_size[0] and h >= min_size[1]
    assert w <= 3000 and h <= 3000
    assert img.std() > 5          # not a blank page


def test_write_figures_writes_the_pngs(tmp_path, model):
    paths = figures.write_figures(tmp_path / "out", model=model)
    names = [p.rsplit("/", 1)[-1] for p in map(str, paths)]
    assert names == ["modes.png", "shape_space.png", "basis.png", "fit.png", "morph.png", "edit.png"]
    for p in paths:
        assert (tmp_path / "out" / p.split("/")[-1]).stat().st_size > 10_000
        _check_png(p)


def test_write_figures_trains_on_the_train_folder(tmp_path, model, data, monkeypatch):
    """Without a model, write_figures(out_dir) trains one on data_dir/train
    (the training itself is replaced by the module's model, to stay fast)."""
    calls = []

    def fake_train(images, shapes, **kwargs):
        calls.append((len(images), len(shapes), kwargs))
        return model

    monkeypatch.setattr(aam.AAM, "train", staticmethod(fake_train))
    paths = figures.write_figures(tmp_path)
    assert len(calls) == 1
    n_images, n_shapes, kwargs = calls[0]
    assert n_images == n_shapes == len(data[0].shapes)
    assert kwargs["contours"] == data[0].contours
    assert len(paths) == 6
    for p in paths:
        _check_png(p)


def test_mode_sweep_coordinates_are_exact(model):
    sm = model.shape_model
    for mode in range(min(3, sm.n_modes)):
        shapes = figures.mode_sweep(sm, mode, sigmas=(-2, 0, 2))
        assert shapes.shape == (3, sm.n_points, 2)
        np.testing.assert_allclose(shapes[1], sm.mean, atol=1e-12)   # middle column: the mean
        for v, shape in zip((-2, 0, 2), shapes):
            # placed in an image by some pose, the shape projects back to c = v e_mode
            posed = aam.procrustes.apply_similarity(shape, np.array([150.0, 20.0, 128.0, 120.0]))
            c, _ = sm.project(posed)
            expected = np.zeros(sm.n_modes)
            expected[mode] = v
            np.testing.assert_allclose(c, expected, atol=1e-7)
        # +2σ and -2σ are symmetric about the mean, 2σ_k along the unit mode
        np.testing.assert_allclose(shapes[2] - shapes[1], 2 * sm.sigmas[mode] * sm.modes[mode], atol=1e-12)
        np.testing.assert_allclose(shapes[0] + shapes[2], 2 * sm.mean, atol=1e-12)


def test_mode_sweep_rejects_missing_mode(model):
    with pytest.raises(ValueError, match="mode"):
        figures.mode_sweep(model.shape_model, model.shape_model.n_modes)


def test_shape_coordinates_are_the_projections(model, data):
    train, test = data
    sm = model.shape_model
    coords = figures.shape_coordinates(sm, test.shapes)
    assert coords.shape == (len(test.shapes), sm.n_modes)
    for c, s in zip(coords, test.shapes):
        np.testing.assert_allclose(c, sm.project(s)[0])
    # the training set is centred in shape space with unit variance per mode (up to the
    # small difference between Procrustes alignment and per-shape projection)
    c_train = figures.shape_coordinates(sm, train.shapes)
    np.testing.assert_allclose(c_train.mean(axis=0), 0, atol=0.01)
    np.testing.assert_allclose(c_train.var(axis=0, ddof=1), 1, rtol=0.05)


def test_error_history_starts_at_initial_error(model, data):
    _, test = data
    image, gt = test[1]
    box = aam.evaluation.perturbed_box(gt, np.random.default_rng(3))
    result = model.fit(image, box=box, n_starts=1)
    err = figures.error_history(result, gt)
    assert len(err) == len(result.history) == 1 + int(result.regressed) + sum(result.n_iter)
    assert err[0] == pytest.approx(result.initial_error(gt))
    assert err[-1] == pytest.approx(result.error(gt))


def test_figures_with_a_small_model(tmp_path, data):
    """Fewer modes than the figures ask for: rows and panels shrink, nothing breaks."""
    train, _ = data
    small = aam.AAM.train(train.images[:12], train.shapes[:12], contours=train.contours, scales=(1.0,),
                          frame_pixels=2000, n_shape_modes=2, n_texture_modes=2, detector=False,
                          features="intensity")
    assert small.shape_model.n_modes == 2
    _check_png(figures.modes_figure(small, tmp_path / "m.png"))
    _check_png(figures.basis_figure(small, tmp_path / "b.png"))
    _check_png(figures.shape_space_figure(small, train.shapes[:12], tmp_path / "s.png"))
