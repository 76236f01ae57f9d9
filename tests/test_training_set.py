"""Training from a folder, a Dataset or (image, points) pairs, read again on each pass: the same models as from
lists, a memory that does not grow with the images, the batched texture PCA close to the exact one."""

import tracemalloc

import numpy as np
import pytest

import aam
import aam.training_passes
from aam.errors import ParameterTypeError, ShapeError
from aam.incremental_pca import IncrementalPCA
from aam.pca import PCA
from aam.training_set import as_training_set

FOLDER = "data/synthetic/train"
OPTIONS = {"start_regression": {"n_samples": 3}, "detector": False, "max_texture_modes": 20}


def _arrays(model):
    model.meta["training_seconds"] = 0.0
    return {**{f"shape {k}": v for k, v in vars(model.shape_model.pca).items() if isinstance(v, np.ndarray)},
            **{f"level {i} texture {k}": v for i, level in enumerate(model.levels)
               for k, v in vars(level.texture.pca).items() if isinstance(v, np.ndarray)},
            **{f"stage {k}": v for k, v in enumerate(model.start_regressor.stages)}}


def _same(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


class _Pairs:
    """A re-iterable of (image, points), read from the folder on each pass (not a sequence)."""

    def __init__(self, dataset, change_on_pass=None):
        self.dataset, self.change_on_pass, self.passes = dataset, change_on_pass, 0

    def __iter__(self):
        self.passes += 1
        for i in range(len(self.dataset)):
            image, points = self.dataset[i]
            yield image, points + (1.0 if self.passes == self.change_on_pass else 0.0)


@pytest.fixture(scope="module")
def dataset():
    return aam.load_dataset(FOLDER, read_images=False).subset(range(16))


@pytest.fixture(scope="module")
def from_lists(dataset):
    return _arrays(aam.AAM.train([image for image, _ in dataset], dataset.shapes, **OPTIONS))


def test_a_dataset_pairs_and_a_reiterable_train_the_model_lists_do(dataset, from_lists):
    _same(from_lists, _arrays(aam.AAM.train(dataset, **OPTIONS)))
    _same(from_lists, _arrays(aam.AAM.train([(image, points) for image, points in dataset], **OPTIONS)))
    pairs = _Pairs(dataset)
    _same(from_lists, _arrays(aam.AAM.train(pairs, **OPTIONS)))
    assert pairs.passes == 2                   # the landmarks; the textures and views (all views held)


def test_a_folder_trains_with_its_contours():
    model = aam.ASM.train(FOLDER)
    assert model.meta["n_training_images"] == 60
    assert model.contours == aam.load_dataset(FOLDER, read_images=False).contours


def test_an_iterator_is_refused_and_a_reiterable_that_changes_is_caught(dataset):
    with pytest.raises(ParameterTypeError, match="iterator, which can be read only once"):
        aam.AAM.train(iter(list(dataset)), **OPTIONS)
    with pytest.raises(ShapeError, match="changed between two passes"):
        aam.AAM.train(_Pairs(dataset, change_on_pass=2), **OPTIONS)
    with pytest.raises(ParameterTypeError, match="pair"):
        as_training_set([np.zeros((5, 5))] * 3)
    with pytest.raises(ParameterTypeError, match="expected images and shapes"):
        as_training_set(42)


def test_asm_on_two_processes_is_the_same_model(dataset):
    one, two = (aam.ASM.train(dataset, jobs=jobs) for jobs in (1, 2))
    for a, b in zip(one.profile_means + one.profile_icovs, two.profile_means + two.profile_icovs):
        assert np.array_equal(a, b)


def test_incremental_pca_recovers_the_exact_modes():
    rng = np.random.default_rng(3)
    data = (rng.normal(size=(400, 6)) * [9, 6, 4, 3, 2, 1.5]) @ np.linalg.qr(rng.normal(size=(60, 6)))[0].T
    data += rng.normal(0, 0.3, data.shape)
    online = IncrementalPCA(n_carried=12)
    for batch in np.array_split(data, 9):
        online.add(batch)
    pca, exact = online.pca(n_modes=6), PCA.fit(data, n_modes=6)
    assert np.allclose(pca.mean, exact.mean) and np.isclose(pca.total_variance, exact.total_variance)
    assert np.allclose(pca.variances, exact.variances, rtol=0.02)
    cosines = np.linalg.svd(pca.components @ exact.components.T, compute_uv=False)   # of the principal angles
    assert cosines.min() > 0.999
    with pytest.raises(ShapeError, match="no variation"):
        flat = IncrementalPCA(3)
        flat.add(np.ones((4, 5)))
        flat.pca()


def test_batched_texture_pca_fits_like_the_exact_one(dataset, test_set, monkeypatch):
    exact = aam.AAM.train(dataset, **OPTIONS)
    monkeypatch.setattr(aam.training_passes, "HELD_TEXTURE_BYTES", 0)
    monkeypatch.setattr(aam.training_passes, "TEXTURE_BATCH", 5)
    batched = aam.AAM.train(dataset, **OPTIONS)
    for a, b in zip(exact.levels, batched.levels):
        cosines = np.linalg.svd(a.texture.modes[:10].reshape(10, -1) @ b.texture.modes[:10].reshape(10, -1).T,
                                compute_uv=False)
        assert cosines.min() > 0.99
    rng = np.random.default_rng(0)
    boxes = [aam.evaluation.perturbed_box(s, rng) for s in test_set.shapes[:8]]
    errors = [[aam.evaluation.normalised_error(m.fit(im, box=b).points, s)
               for im, b, s in zip(test_set.images[:8], boxes, test_set.shapes[:8])] for m in (exact, batched)]
    assert abs(np.mean(errors[0]) - np.mean(errors[1])) < 0.002


def _peak_bytes(n):
    data = aam.load_dataset(FOLDER, read_images=False).subset(range(n))
    tracemalloc.start()
    try:
        aam.AAM.train(data, start_regression={"n_samples": 2}, detector=False, max_texture_modes=4, frame_pixels=600,
                      jobs=1)        # (threads hold a few more images and batches in flight, as many whatever n)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_training_memory_does_not_grow_with_the_images(monkeypatch):
    """With the limits a large set reaches, set for a small one: the peak of the allocations (tracemalloc)
    training on 60 images is that on 15 (measured: 1.00x; holding the textures and views gave 1.25x, the
    images 2.3x)."""
    monkeypatch.setattr(aam.training_passes, "HELD_TEXTURE_BYTES", 0)
    monkeypatch.setattr(aam.training_passes, "HELD_VIEW_BYTES", 0)
    monkeypatch.setattr(aam.training_passes, "TEXTURE_BATCH", 8)
    monkeypatch.setattr(aam.start_regression, "BATCH", 16)
    _peak_bytes(15)                            # the first training's own allocations (imports, caches)
    small, large = _peak_bytes(15), _peak_bytes(60)
    assert large <= 1.1 * small, (small, large)


@pytest.mark.parametrize("rank", [30, 6])             # full, and fewer directions than samples
def test_pca_of_fewer_samples_than_values_is_the_svds(rank):
    """PCA.fit takes the samples' Gram matrix when they are fewer than their values (textures): the
    variances and modes of the SVD of the centred data."""
    rng = np.random.default_rng(1)
    data = rng.normal(size=(40, rank)) * np.geomspace(10, 0.1, rank) @ rng.normal(size=(rank, 500)) + 3.0
    pca = PCA.fit(data, variance=1.0)
    _, s, vt = np.linalg.svd(data - data.mean(axis=0), full_matrices=False)
    exact = s ** 2 / 39
    assert pca.n_modes == min(rank, 39)                   # the rank of the centred data, no rounding noise
    assert np.allclose(pca.variances, exact[:pca.n_modes], rtol=1e-9)
    assert np.allclose(np.abs(np.sum(pca.components * vt[:pca.n_modes], axis=1)), 1.0, atol=1e-9)
    assert np.allclose(pca.components @ pca.components.T, np.eye(pca.n_modes), atol=1e-9)
    assert np.isclose(pca.total_variance, exact.sum(), rtol=1e-12)
