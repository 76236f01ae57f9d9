"""The Active Shape Model: a point distribution model plus gray-level profile models.

The classical recipe of Cootes, Taylor, Cooper and Graham (CVIU 1995), as
refined in Cootes & Taylor's technical report:

- a point distribution model (:class:`~aam.shape_model.ShapeModel`);
- at every level of a Gaussian pyramid (:mod:`.pyramid`) and every
  landmark, a statistical model of the image *profile* across the boundary
  (:mod:`.profiles`): the derivative of the gray levels sampled along the
  landmark's normal, divided by the sum of its absolute values (so lighting
  gain and offset drop out), with its mean ``g_mean`` and the inverse of its
  regularised covariance ``S^-1``;
- search (:mod:`.search`): every landmark moves to where its profile
  matches the model best along its normal, then the shape model explains
  the moved points within its plausible region, coarse to fine.

Faces are brought to a fixed reference scale first (a face size of 150
pixels by default); profiles are sampled with a spacing of one pixel of
their level, so coarse levels see larger structures and search a range
``2**l`` times wider.
"""

from __future__ import annotations

import os
import time

import numpy as np
from numpy.typing import ArrayLike

from ..boxes import BOX_KINDS, box_relation, shape_in_box
from ..errors import ModelFileError, ParameterError, ParameterTypeError
from ..evaluation import bounding_box
from ..evaluation import face_size as face_size_of
from ..fitting.protocol import check_model_meta, model_file_errors
from ..fitting.result import FitResult
from ..geometry import fit_similarity, similarity_scale
from ..landmarks import default_contours, validate_contours
from ..limits import MAX_LEVELS
from ..model_file import read_model_file, write_model_file
from ..shape_model import ShapeModel, chi_bound
from ..training_set import as_training_set, map_in_order
from ..threads import on_one_blas_thread
from ..validation import as_choice, as_count, as_fraction, as_number, as_positive, per_level_counts
from .profiles import TINY, profile_rows, sample_profiles
from .pyramid import crop_pyramid
from .search import FIRST_MODE_STARTS, ASMFitter

__all__ = ["ASM", "load_asm", "MAX_PROFILE_LENGTH", "MAX_SEARCH_LENGTH"]

#: Derivatives per profile at most (13 by default; Cootes et al. use 7 to 15). A search iteration
#: compares ``2 k + 1`` profiles of ``L`` against an ``L x L`` inverse covariance per landmark, so
#: these two bound its time (~3e7 operations for 68 landmarks at both limits).
MAX_PROFILE_LENGTH = 63
#: Offsets ``-k..k`` searched per iteration at most (3 by default).
MAX_SEARCH_LENGTH = 50


class ASM:
    """Active Shape Model: a shape model plus per-level profile models.

    Build one with :meth:`ASM.train`, fit it with :meth:`fit`, keep it with
    :meth:`save` / :func:`load_asm`.

    Attributes
    ----------
    shape_model : ShapeModel
    profile_means : list of (R, L) ndarray
        Mean normalised derivative profile of every row, finest level first.
    profile_icovs : list of (R, L, L) ndarray
        Inverse of each row's regularised profile covariance.
    profile_length : int
        ``L``, derivatives per profile (odd).
    search_length : int
        ``k``: offsets ``-k..k`` (pixels of each level) are tried.
    reference_scale : float
        Scale (of the similarity from the normalised mean) the image is brought to.
    meta : dict
        Training information, the box relation and the shape bound quantile.

    shape_bound : float
        Fitted shapes are kept within ``sum c**2 <= shape_bound**2``.
    noise : float
        The landmark noise variance (pixels^2 of each level) of the search's shape prior.
    loaded_from : tuple or None
        The :func:`aam.files.file_identity` of the file :func:`aam.load_model` read it from; None
        for a model made here.

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> asm = ASM.train(data.images[:20], data.shapes[:20])
    >>> image, truth = data[0]
    >>> result = asm.fit(image, box=aam.evaluation.bounding_box(truth))
    >>> result.points.shape, bool(result.error(truth) < 0.05)
    ((68, 2), True)
    """

    kind = "ASM"

    def __init__(self, shape_model: ShapeModel, profile_means, profile_icovs, profile_length: int,
                 search_length: int, reference_scale: float, meta: dict | None = None):
        if not isinstance(shape_model, ShapeModel):
            raise ParameterTypeError(f"shape_model: expected an aam.ShapeModel, got {type(shape_model).__name__}")
        self.shape_model = shape_model
        self.profile_length = _profile_length(profile_length)
        self.search_length = as_count(search_length, "search_length", 1, MAX_SEARCH_LENGTH,
                                      "aam.asm.model.MAX_SEARCH_LENGTH")
        self.reference_scale = as_positive(reference_scale, "reference_scale")
        self.meta = check_model_meta(meta)
        self.profile_means, self.profile_icovs = self._check_profiles(profile_means, profile_icovs)
        self.loaded_from = None
        sm = shape_model
        # the box hypotheses' shapes, centred with a landmark box of unit width + height
        self._mode_starts = []
        for value in FIRST_MODE_STARTS:
            c = np.zeros(sm.n_modes)
            c[:1] = value
            shape = sm.instance(c)
            lo, hi = shape.min(axis=0), shape.max(axis=0)
            self._mode_starts.append((shape - 0.5 * (lo + hi)) / max(np.sum(hi - lo), TINY))
        quantile = as_number(self.meta.get("shape_quantile", 0.99), "shape_quantile", 0.0, 1.0, open_minimum=True,
                             open_maximum=True)
        self.shape_bound = chi_bound(quantile, sm.n_modes)
        self.noise = as_number(self.meta.get("noise", 1.0), "noise", 0.0)
        if self.meta.get("n_shape") is not None:
            per_level_counts(self.meta["n_shape"], self.n_levels, sm.n_modes, "n_shape")
        self._fitters = {}        # the fitters built by fitter(), by their settings

    def _check_profiles(self, profile_means, profile_icovs):
        """The profile models as float64 arrays, one pair per level, of the rows' and profile's sizes, finite."""
        if not isinstance(profile_means, (list, tuple)) or not isinstance(profile_icovs, (list, tuple)):
            raise ParameterTypeError("profile_means, profile_icovs: expected a list of arrays per level")
        if not 1 <= len(profile_means) <= MAX_LEVELS or len(profile_icovs) != len(profile_means):
            raise ParameterError(f"profile_means, profile_icovs: expected 1 to {MAX_LEVELS} levels "
                                 f"(aam.limits.MAX_LEVELS) of both, got {len(profile_means)} and {len(profile_icovs)}")
        n, length = self.shape_model.n_points, self.profile_length
        r = len(profile_rows(self.shape_model.contours or default_contours(n), n)["point"])
        means, icovs = [], []
        for i, (m, s) in enumerate(zip(profile_means, profile_icovs)):
            try:
                m, s = np.ascontiguousarray(m, dtype=np.float64), np.ascontiguousarray(s, dtype=np.float64)
            except (TypeError, ValueError):
                raise ParameterTypeError(f"level {i}: profile model not numeric") from None
            if m.shape != (r, length) or s.shape != (r, length, length):
                raise ParameterError(f"level {i}: profile model has shapes {m.shape}, {s.shape}; "
                                     f"expected ({r}, {length}) and ({r}, {length}, {length})")
            if not (np.all(np.isfinite(m)) and np.all(np.isfinite(s))):
                raise ParameterError(f"level {i}: profile model is not finite")
            means.append(m)
            icovs.append(s)
        return means, icovs

    # -- training ---------------------------------------------------------
    @classmethod
    @on_one_blas_thread          # the same model whatever the number of cores (aam.threads)
    def train(cls, images, shapes=None, *, levels: int = 4, profile_length: int = 13, search_length: int = 3,
              contours=None, n_shape_modes: int | None = None, shape_variance: float = 0.98,
              face_size: float | None = 150.0, regularisation: float = 0.05, shape_quantile: float = 0.99,
              noise: float = 8.0, jobs: int = 1, client=None) -> ASM:
        """Train an ASM from images and their landmarks.

        Parameters
        ----------
        images : sequence of ndarray, or a folder, an aam.Dataset, or (image, points) pairs
            As OpenCV loads them (gray or BGR, uint8 or float); without `shapes`, a training set
            :func:`aam.training_set.as_training_set` takes, its images read when needed.
        shapes : sequence of (N, 2) array_like, optional
            Landmarks of each image, in pixels.
        levels : int
            Pyramid levels (each half the resolution of the one below).
        profile_length : int
            Derivatives per profile, odd (``2m + 1``, centred on the landmark).
        search_length : int
            Offsets ``-k..k`` (pixels of the level) searched per iteration.
        contours : list of (indices, closed), optional
            Give the normals; `default_contours` (iBUG 68 for 68 points) if omitted.
        n_shape_modes, shape_variance
            Modes of the shape model (a count overrides the variance fraction).
        face_size : float or None
            Face size (mean of the landmark box's width and height), in
            pixels, the finest level works at: every image is cropped and
            scaled to it once. None keeps the median training size.
            Cross-validated inside the training sets (3 folds, three
            hypotheses): IMM 0.0369 at 100 px, 0.0348 at 125, 0.0309 at 150,
            0.0303 at 175; LFPW 0.0715, 0.0615, 0.0497, 0.0502 (0.0496 at 200).
        regularisation : float
            Each profile covariance gets ``regularisation * trace / L`` added
            to its diagonal before it is inverted.
        shape_quantile : float
            Fitted shapes are kept within ``sum c**2 <= chi2.ppf(shape_quantile, K)``.
        noise : float
            Variance, in squared pixels of each level, assumed for the
            landmark positions the profile search proposes: the weight of
            the Gaussian shape prior (0: plain least squares).
        jobs : int
            Processes for the per-image work (each image's profiles, :func:`aam.batch.map_model`):
            1 here, 0 one per core. The model is the same whatever `jobs`.
        client : dask.distributed.Client, optional
            Do the per-image work on this Dask cluster instead.

        Returns
        -------
        ASM

        Raises
        ------
        ParameterTypeError, ParameterError
            For an option of the wrong type or value, or past a limit, before any work.
        ShapeError
            For shapes that do not vary beyond their pose (:data:`aam.pca.NO_VARIATION`).
        """
        start = time.perf_counter()
        data = as_training_set(images, shapes)
        shapes = data.shapes
        contours = data.contours if contours is None else contours
        n = len(shapes[0])
        levels = as_count(levels, "levels", 1, MAX_LEVELS, "aam.limits.MAX_LEVELS")
        profile_length = _profile_length(profile_length)
        search_length = as_count(search_length, "search_length", 1, MAX_SEARCH_LENGTH,
                                 "aam.asm.model.MAX_SEARCH_LENGTH")
        regularisation = as_number(regularisation, "regularisation", 0.0)
        shape_quantile = as_number(shape_quantile, "shape_quantile", 0.0, 1.0, open_minimum=True, open_maximum=True)
        noise = as_number(noise, "noise", 0.0)
        face_size = None if face_size is None else as_positive(face_size, "face_size")
        n_shape_modes = None if n_shape_modes is None else as_count(n_shape_modes, "n_shape_modes")
        shape_variance = as_fraction(shape_variance, "shape_variance")
        jobs = as_count(jobs, "jobs", maximum=1024)      # as aam.batch.n_jobs (imported only for a pool)
        contours = validate_contours(default_contours(n) if contours is None else contours, n)
        shape_model = ShapeModel.train(shapes, n_modes=n_shape_modes, variance=shape_variance,
                                       contours=contours)
        mean = shape_model.mean
        scales = np.array([similarity_scale(fit_similarity(mean, s)) for s in shapes])
        if face_size is None:
            reference_scale = float(np.median(scales))
        else:
            sizes = np.array([face_size_of(s) for s in shapes])
            reference_scale = float(face_size * np.median(scales / np.maximum(sizes, TINY)))
        rows = profile_rows(contours, n)
        half = (profile_length + 1) // 2                  # samples either side
        context = (mean, reference_scale, rows, profile_length, (half + 2) * 2 ** (levels - 1), levels)
        items = ((i, image, shape, scale) for i, (image, shape, scale) in enumerate(zip(data.images(), shapes, scales)))
        sums = sums_of_squares = None                     # of each row's profiles, per level: never all held
        for _, profiles in map_in_order(_profile_work, items, context, jobs, client):
            if sums is None:
                sums = [np.zeros_like(p) for p in profiles]
                sums_of_squares = [np.zeros(p.shape + (p.shape[-1],)) for p in profiles]
            for lv, p in enumerate(profiles):
                sums[lv] += p
                sums_of_squares[lv] += p[:, :, None] * p[:, None, :]
        means, icovs = [], []
        eye = np.eye(profile_length)
        m_images = len(shapes)
        for lv in range(levels):
            m = sums[lv] / m_images
            cov = (sums_of_squares[lv] - m_images * m[:, :, None] * m[:, None, :]) / max(1, m_images - 1)
            lam = regularisation * np.trace(cov, axis1=1, axis2=2) / profile_length + 1e-6
            icovs.append(np.linalg.inv(cov + lam[:, None, None] * eye))
            means.append(m)
        meta = {
            "n_training_images": len(shapes),
            "training_seconds": round(time.perf_counter() - start, 3),
            "regularisation": float(regularisation),
            "shape_quantile": float(shape_quantile),
            "noise": float(noise),
            "box_init": {"landmarks": box_relation(mean, shapes, [bounding_box(s) for s in shapes])},
        }
        return cls(shape_model, means, icovs, profile_length, search_length, reference_scale, meta)

    # -- properties -------------------------------------------------------
    @property
    def n_points(self) -> int:
        return self.shape_model.n_points

    @property
    def n_levels(self) -> int:
        return len(self.profile_means)

    @property
    def contours(self) -> list:
        return self.shape_model.contours

    def __repr__(self):
        return (f"ASM(n_points={self.n_points}, shape_modes={self.shape_model.n_modes}, "
                f"levels={self.n_levels}, profile_length={self.profile_length}, "
                f"search_length={self.search_length}, reference_scale={self.reference_scale:.1f})")

    def shape_from_box(self, box: ArrayLike, kind: str = "landmarks") -> np.ndarray:
        """The mean shape placed in a landmark box ``(x, y, w, h)`` as training learnt it (:mod:`aam.boxes`).

        `kind` is accepted for symmetry with :meth:`aam.AAM.shape_from_box`;
        an ASM learns the landmark-box relation only.
        """
        if kind != "landmarks":
            as_choice(kind, BOX_KINDS, "kind")
            raise ParameterError(f"box: the ASM has no {kind!r} box relation (only 'landmarks')")
        relation = self.meta.get("box_init", {}).get("landmarks")
        if relation is None:
            raise ParameterError("box: the ASM has no box relation (its meta has no box_init)")
        return shape_in_box(self.shape_model.mean, box, relation)

    # -- fitting ----------------------------------------------------------
    def start_shapes(self, box: ArrayLike, n_starts: int = 3) -> list[np.ndarray]:
        """Start shapes for a landmark box, one per hypothesis of the search.

        The first is the mean placed as training learnt (:meth:`shape_from_box`).
        The others move along the first shape mode (``c_1`` from
        :data:`FIRST_MODE_STARTS`: -1.5, +1.5, -3, +3 sigmas; on faces, the
        turn of the head), each scaled and centred so that its landmark box
        has the first one's centre and size (mean of width and height): a
        turned face fills its box differently from a frontal one, and the
        box, not the mean's pose, is what the caller knows.
        """
        n_starts = as_count(n_starts, "n_starts", 1, len(FIRST_MODE_STARTS))
        first = self.shape_from_box(box)
        lo, hi = first.min(axis=0), first.max(axis=0)
        size, centre = np.sum(hi - lo), 0.5 * (lo + hi)
        return [first] + [unit * size + centre for unit in self._mode_starts[1:n_starts]]

    def fitter(self, *, n_shape=None) -> ASMFitter:
        """The :class:`~aam.asm.search.ASMFitter` of these settings, built once and kept by the model.

        `n_shape`: at most this many shape modes per level (coarse to fine), an
        int or one per level; by default ``meta["n_shape"]``, else all.
        """
        if n_shape is None:
            n_shape = self.meta.get("n_shape")
        key = tuple(per_level_counts(n_shape, self.n_levels, self.shape_model.n_modes, "n_shape"))
        if key not in self._fitters:
            self._fitters[key] = ASMFitter(self, n_shape=key)
        return self._fitters[key]

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, criteria=None, keep_history: bool = True,
            method: str = "asm", n_shape=None, n_starts: int = 3) -> FitResult:
        """Search the image for the shape, coarse to fine (:meth:`aam.asm.search.ASMFitter.fit`).

        Parameters
        ----------
        image : ndarray
            Gray or BGR, as OpenCV loads it.
        box : (x, y, w, h), optional
            Landmark-box-like face box; the search starts from
            :meth:`start_shapes` in it.
        initial_shape : (N, 2) array_like, optional
            Start from these landmarks instead (projected onto the model; a
            single hypothesis).
        criteria : (type, max_iter, eps), optional
            OpenCV-style termination per level. Default :data:`aam.asm.search.DEFAULT_ASM_CRITERIA`.
        keep_history : bool
            Record the landmarks after every iteration (of the hypothesis kept).
        method : {"asm"}
            Accepted for symmetry with :meth:`aam.AAM.fit`.
        n_shape : int or sequence of int, optional
            At most this many shape modes per level (coarse to fine); all by default.
        n_starts : int, 1 to 5
            Hypotheses from a box (:meth:`start_shapes`).

        Returns
        -------
        FitResult
            ``params["appearance"]`` is empty; ``residual`` is the mean profile
            Mahalanobis distance at the final shape (finest level).
        """
        if method != "asm":
            as_choice(method, ("asm",), "method")
        return self.fitter(n_shape=n_shape).fit(image, box=box, initial_shape=initial_shape, criteria=criteria,
                                                n_starts=n_starts, keep_history=keep_history)

    # -- files ------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the model to `path` (``.npz``, no pickle); see :mod:`aam.model_file`."""
        arrays = dict(self.shape_model.to_arrays("shape_"))
        for i, (m, s) in enumerate(zip(self.profile_means, self.profile_icovs)):
            arrays[f"level{i}_profile_mean"] = m
            arrays[f"level{i}_profile_icov"] = s
        meta = {
            "n_points": self.n_points,
            "n_levels": self.n_levels,
            "profile_length": self.profile_length,
            "search_length": self.search_length,
            "reference_scale": self.reference_scale,
            "contours": [[list(idx), closed] for idx, closed in self.contours],
            "training": self.meta,
        }
        write_model_file(path, self.kind, meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> ASM:
        """Read a model written by :meth:`save`; raises `ModelFileError` naming the file."""
        path = os.fspath(path)
        meta, arrays = read_model_file(path, kind=cls.kind)
        return cls.from_model_file(path, meta, arrays)

    @classmethod
    def from_model_file(cls, path: str, meta: dict, arrays: dict) -> ASM:
        """The model held by a model file's `meta` and `arrays` (:func:`aam.model_file.read_model_file`),
        checked completely before anything is built on it; `path` names the file in errors.

        Raises
        ------
        ModelFileError
            Naming `path` and what is wrong.
        """
        with model_file_errors(path, "ASM"):
            n = as_count(meta["n_points"], "n_points", minimum=1)
            n_levels = as_count(meta["n_levels"], "n_levels", 1, MAX_LEVELS, "aam.limits.MAX_LEVELS")
            training = meta.get("training", {})
            if not isinstance(training, dict) or not isinstance(training.get("box_init"), dict) \
                    or "landmarks" not in training["box_init"]:
                raise ModelFileError(f"{path}: no landmark box relation (training: box_init: landmarks)")
            shape_model = ShapeModel.from_arrays(arrays, "shape_", meta.get("contours", []))
            if shape_model.n_points != n:
                raise ModelFileError(f"{path}: shape model does not have {n} points")
            means = [arrays[f"level{i}_profile_mean"] for i in range(n_levels)]
            icovs = [arrays[f"level{i}_profile_icov"] for i in range(n_levels)]
            return cls(shape_model, means, icovs, meta["profile_length"], meta["search_length"],
                       meta["reference_scale"], training)


def _profile_length(value) -> int:
    """A profile length: an odd count from 1 to :data:`MAX_PROFILE_LENGTH`."""
    length = as_count(value, "profile_length", 1, MAX_PROFILE_LENGTH, "aam.asm.model.MAX_PROFILE_LENGTH")
    if length % 2 == 0:
        raise ParameterError(f"profile_length: must be a positive odd number, got {length}")
    return length


def load_asm(path: str | os.PathLike) -> ASM:
    """Load an :class:`ASM` written by :meth:`ASM.save`.

    Raises
    ------
    ModelFileError
        When the file is missing, truncated, of another format version or
        kind, holds pickled objects or is inconsistent.
    """
    return ASM.load(path)


def _profile_work(context, item):
    """One training image's profiles, ``(R, L)`` per level (the task :meth:`ASM.train` maps)."""
    i, image, shape, scale = item
    mean, reference_scale, rows, profile_length, pad_ref, levels = context
    f = reference_scale / scale
    pyramid, f, shift = crop_pyramid(image, shape, f, pad_ref / f, levels, name=f"images[{i}]")
    a, b, _, _ = fit_similarity(mean, shape)
    rotation = np.array([a, b]) / np.hypot(a, b)
    x = shape * f + shift
    return [sample_profiles(pyramid[lv], x / 2 ** lv, rotation, rows, 0, profile_length)[0][:, 0]
            for lv in range(levels)]
