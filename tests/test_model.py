import json

import cv2
import numpy as np
import pytest

import aam
import aam.features
from aam.model_file import FORMAT_VERSION, read_model_file, write_model_file
from aam.geometry import apply_similarity


def toy_dataset(n=30, seed=0, size=200):
    """Images made by warping a smooth texture with 2 modes onto shapes with 2
    modes: the ground truth of shape and texture is known exactly."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, 14, endpoint=False)
    base = np.vstack([np.stack([np.cos(t), 1.2 * np.sin(t)], 1),
                      [[-0.4, -0.3], [0.4, -0.3], [0.0, 0.1], [0.0, 0.6]]])
    mode1 = np.zeros_like(base); mode1[-1, 1] = 0.3; mode1[-2, 1] = 0.1       # mouth / nose move
    mode2 = np.zeros_like(base); mode2[:14, 0] = 0.15 * np.cos(t)               # face widens
    warp = aam.PiecewiseAffineWarp.from_shape(base, n_pixels=4000)
    x, y = warp.pixels.T / warp.frame_size[0]
    tex0 = 120 + 40 * np.sin(9 * x) * np.cos(7 * y)
    tex1 = 30 * np.cos(13 * y)
    tex2 = 25 * np.sin(11 * x + 3 * y)
    images, shapes = [], []
    for _ in range(n):
        shape = base + rng.normal() * mode1 + rng.normal() * mode2
        th = rng.uniform(-0.2, 0.2)
        s = rng.uniform(45, 60)
        pts = apply_similarity(shape, [s * np.cos(th), s * np.sin(th), *rng.uniform(90, 110, 2)])
        texture = tex0 + rng.normal() * tex1 + rng.normal() * tex2
        bg = cv2.GaussianBlur(rng.uniform(0, 255, (size, size)).astype(np.float32), (0, 0), 3)
        warp_to = aam.PiecewiseAffineWarp(warp.reference_shape, warp.triangles, warp.frame_size)
        img, _ = warp_to.render(texture.astype(np.float32), pts, image=bg)
        images.append(np.clip(img, 0, 255).astype(np.uint8))
        shapes.append(pts)
    return images, shapes


@pytest.fixture(scope="module")
def data():
    return toy_dataset()


@pytest.fixture(scope="module")
def model(data):
    images, shapes = data
    return aam.AAM.train(images, shapes, scales=(0.5, 1.0), frame_pixels=3000, features="intensity",
                         detector=False)


def test_training_finds_the_generating_modes(model):
    assert model.n_points == 18
    assert len(model.levels) == 2 and model.scales == [0.5, 1.0]
    # two shape modes and two texture modes generated the data
    assert model.shape_model.explained_variance_ratio[:2].sum() > 0.95
    tex = model.levels[-1].texture
    assert tex.explained_variance_ratio[:2].sum() > 0.85
    assert abs(model.levels[-1].warp.n_pixels - 3000) < 300
    assert abs(model.levels[0].warp.n_pixels - 750) < 150


def test_synthesize_then_project_recovers_parameters(model):
    lv = model.levels[-1]
    rng = np.random.default_rng(3)
    for _ in range(3):
        c = rng.uniform(-1, 1, model.shape_model.n_modes) * (np.arange(model.shape_model.n_modes) < 2)
        b = np.zeros(lv.texture.n_modes)
        b[:2] = rng.normal(0, 1, 2)
        pose = lv.reference_pose * [1, 1, 0, 0] + [0, 0, 100, 100]
        image, points = model.synthesize(c, b, pose=pose, image_size=(200, 200))
        c2, b2, pose2 = model.project(image, points)
        np.testing.assert_allclose(c2, c, atol=1e-8)
        np.testing.assert_allclose(pose2, pose, atol=1e-6)
        assert np.abs(b2[:2] - b[:2]).max() < 0.05


def test_project_is_gain_and_bias_invariant(model, data):
    images, shapes = data
    c, b, _ = model.project(images[0], shapes[0])
    brighter = np.clip(images[0].astype(np.float32) * 0.7 + 30, 0, 255)
    _, b2, _ = model.project(brighter, shapes[0])
    assert np.abs(b2[:2] - b[:2]).max() < 0.05


def test_save_load_round_trip_is_exact(model, data, tmp_path):
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = aam.load_model(path)
    assert isinstance(loaded, aam.AAM) and repr(loaded) == repr(model)
    _, a1 = read_model_file(path)
    model.save(tmp_path / "again.npz")
    loaded.save(tmp_path / "again2.npz")
    _, a2 = read_model_file(tmp_path / "again2.npz")
    assert a1.keys() == a2.keys()
    for k in a1:
        assert a1[k].dtype == a2[k].dtype and np.array_equal(a1[k], a2[k]), k
    for lv, lv2 in zip(model.levels, loaded.levels):
        assert np.array_equal(lv.warp.mask, lv2.warp.mask)
        assert np.array_equal(lv.warp.barycentric, lv2.warp.barycentric)
    images, shapes = data
    assert np.array_equal(model.sample(images[1], shapes[1]), loaded.sample(images[1], shapes[1]))
    assert loaded.contours == model.contours


def _rewrite(path, out, edit_meta=None, extra=None):
    meta, arrays = read_model_file(path)
    if edit_meta:
        edit_meta(meta)
    arrays.update(extra or {})
    arrays["__meta__"] = np.array(json.dumps(meta))
    with open(out, "wb") as f:
        np.savez(f, **arrays)


def test_bad_model_files_are_refused(model, tmp_path):
    good = tmp_path / "good.npz"
    model.save(good)
    with pytest.raises(aam.ModelFileError, match="no such model file"):
        aam.load_model(tmp_path / "missing.npz")
    data = good.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(aam.ModelFileError, match="truncated.npz.*truncated"):
        aam.load_model(tmp_path / "truncated.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(aam.ModelFileError, match="text.npz"):
        aam.load_model(tmp_path / "text.npz")
    _rewrite(good, tmp_path / "newer.npz", lambda m: m.update(version=FORMAT_VERSION + 1))
    with pytest.raises(aam.ModelFileError, match="version 2"):
        aam.load_model(tmp_path / "newer.npz")
    _rewrite(good, tmp_path / "pickled.npz", extra={"evil": np.array([{"a": 1}], dtype=object)})
    with pytest.raises(aam.ModelFileError, match="pickled"):
        aam.load_model(tmp_path / "pickled.npz")
    _rewrite(good, tmp_path / "kind.npz", lambda m: m.update(kind="Banana"))
    with pytest.raises(aam.ModelFileError, match="Banana"):
        aam.load_model(tmp_path / "kind.npz")
    with open(tmp_path / "stranger.npz", "wb") as f:
        np.savez(f, weights=np.zeros(3))
    with pytest.raises(aam.ModelFileError, match="not an aam model"):
        aam.load_model(tmp_path / "stranger.npz")
    # consistent header, inconsistent arrays
    meta, arrays = read_model_file(good)
    arrays["level1_texture_mean"] = arrays["level1_texture_mean"][:10]
    write_model_file(tmp_path / "inconsistent.npz", "AAM", {k: v for k, v in meta.items()
                     if k not in ("format", "version", "kind")}, arrays)
    with pytest.raises(aam.ModelFileError, match="inconsistent.npz"):
        aam.load_model(tmp_path / "inconsistent.npz")


def test_training_input_errors(data):
    images, shapes = data
    with pytest.raises(aam.ShapeError, match="differ in length"):
        aam.AAM.train(images[:3], shapes[:2])
    with pytest.raises(aam.ShapeError, match="at least 2"):
        aam.AAM.train(images[:1], shapes[:1])
    with pytest.raises(aam.ShapeError, match=r"shapes\[1\].*outside"):
        aam.AAM.train(images[:3], [shapes[0], shapes[1] + 5000, shapes[2]])
    with pytest.raises(aam.ShapeError, match=r"shapes\[2\]"):
        aam.AAM.train(images[:3], [shapes[0], shapes[1], shapes[2][:5]])
    with pytest.raises(aam.ImageError, match=r"images\[0\]"):
        aam.AAM.train([None] + images[1:3], shapes[:3])
    with pytest.raises(ValueError, match="features"):
        aam.AAM.train(images[:3], shapes[:3], features="sift")
    with pytest.raises(ValueError, match="scales"):
        aam.AAM.train(images[:3], shapes[:3], scales=(0.5, 2.0))


def test_igo_model_textures_are_orientations(data, tmp_path):
    images, shapes = data
    model = aam.AAM.train(images, shapes, scales=(1.0,), frame_pixels=2000, features="igo", detector=False)
    assert model.levels[0].texture.texture_shape == (model.levels[0].warp.n_pixels, 2)
    feat = aam.features.compute_features(aam.validation.as_gray(images[0]), "igo")
    norms = np.linalg.norm(feat, axis=2)
    assert np.all((np.abs(norms - 1) < 1e-5) | (norms == 0))            # unit vectors (or no gradient)
    tex = model.sample(images[0], shapes[0])                            # interpolated: at most unit length
    assert np.linalg.norm(tex, axis=1).max() <= 1 + 1e-5
    brighter = np.clip(images[0].astype(np.float32) * 0.6 + 40, 0, 255)
    _, b, _ = model.project(images[0], shapes[0])
    _, b2, _ = model.project(brighter, shapes[0])
    assert np.abs(b2[:2] - b[:2]).max() < 0.05                          # gain and bias do not matter
    model.save(tmp_path / "igo.npz")
    assert aam.load_model(tmp_path / "igo.npz").features == "igo"
