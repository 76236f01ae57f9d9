"""Active Shape Model: gray-level profile models and multi-resolution search.

The classical recipe of Cootes, Taylor, Cooper and Graham (CVIU 1995), as
refined in Cootes & Taylor's technical report:

- a point distribution model (:class:`~aam.shape_model.ShapeModel`);
- at every level of a Gaussian pyramid and every landmark, a statistical
  model of the image *profile* across the boundary: the derivative of the
  gray levels sampled along the landmark's normal, divided by the sum of its
  absolute values (so lighting gain and offset drop out), with its mean
  ``g_mean`` and the inverse of its regularised covariance ``S^-1``;
- search: at each offset ``d = -k..k`` along the normal the profile ``g_d``
  is compared with the model by the Mahalanobis distance
  ``f(d) = (g_d - g_mean)^T S^-1 (g_d - g_mean)``; every landmark moves to
  its best offset (refined to a fraction of a pixel by a parabola), then the
  shape model is fitted to the moved points: the pose weighted by match
  quality ``1 / (1 + f / L)``, the coordinates as the MAP estimate under a
  Gaussian prior (landmark noise `noise` pixels^2 of the level), and then
  pulled back into the plausible region ``sum c_k^2 <= chi2_K(0.99)`` (a
  Mahalanobis bound, not a per-mode box); coarse to fine, each level until
  fewer than 10% of the landmarks want to move by more than half the search
  range, or the shape stops moving.

Geometry
--------
Faces are first brought to a fixed *reference scale* (by default a face size
of 100 pixels): the fit crops the image around the start, scales it once so
the face has that size, and builds the pyramid (``cv2.pyrDown``) on the crop. A pixel
``p`` of the crop sits at ``p / 2**l`` on level ``l`` (pyrDown keeps the
centre of its pixel ``i`` on the source's ``2 i``). Profiles are sampled with
a spacing of one pixel of their level, so coarse levels see larger structures
and search a range ``2**l`` times wider.

Samples are taken at half-integer offsets ``t = j - m - 1/2`` (``j = 0..2m+1``)
so that the ``2m + 1`` derivatives (`profile_length`) are centred exactly on
offsets ``-m..m``; a search strip of ``2(k + m) + 2`` samples, all landmarks
read in one ``cv2.remap``, gives the ``2k + 1`` candidate profiles.

Normals
-------
A landmark on a contour takes the normal of the chord between its neighbours
on that contour (the end of an open contour: the chord to its one neighbour);
a landmark on several contours takes the first. A landmark on no contour
(or on a contour of length 1) has no boundary direction: it gets *two*
profile models, one along the model frame's x axis and one along its y axis
(both turned with the current pose), searched independently, so it moves in
2-D. Internally every profile is a *row*; rows map onto points.
"""

import functools
import os
import time

import cv2
import numpy as np

from .errors import AAMError, ModelFileError, ShapeError
from .evaluation import bounding_box
from .evaluation import face_size as face_size_of
from .fitting.fitter import parse_criteria
from .fitting.result import FitResult
from .landmarks import default_contours, validate_contours
from .model import _per_level, box_relation, shape_in_box
from .model_file import read_model_file, write_model_file
from .procrustes import _fit_similarity
from .shape_model import ShapeModel
from .validation import as_gray, as_points, check_image, check_training_set

__all__ = ["ASM", "load_asm", "profile_rows", "DEFAULT_ASM_CRITERIA", "FIRST_MODE_STARTS"]

#: Per level: at most 10 iterations, or stop when the mean landmark motion is
#: below 0.2 pixels of that level.
DEFAULT_ASM_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 0.2)
_TINY = 1e-9
#: First shape coordinates (sigma units) of the hypotheses a box fit starts from, in
#: order; the fit takes the first `n_starts` (3 by default: on IMM, cross-validated in
#: the training persons, 5 cut the error a little more, 0.0369 -> 0.0348, but not on
#: the test persons, at 40% more time).
FIRST_MODE_STARTS = (0.0, -1.5, 1.5, -3.0, 3.0)


# ---------------------------------------------------------------------------
# rows: which profiles a landmark has, and their directions

def profile_rows(contours, n_points):
    """How landmarks map onto profile rows.

    Parameters
    ----------
    contours : list of (indices, closed)
    n_points : int

    Returns
    -------
    dict
        ``point`` (R,) the landmark of each row; ``prev``, ``next`` (Nc,) the
        neighbours whose chord gives the normal of the first ``Nc`` rows
        (contour points, in point order); ``isolated`` (Ni,) the landmarks on
        no contour, whose rows ``Nc .. Nc+Ni-1`` look along the model x axis
        and ``Nc+Ni .. R-1`` along its y axis.
    """
    prev = np.full(n_points, -1)
    nxt = np.full(n_points, -1)
    for idx, closed in contours:
        n = len(idx)
        if n < 2:
            continue
        closed = closed and n >= 3
        for j, p in enumerate(idx):
            if prev[p] >= 0:            # already on an earlier contour
                continue
            prev[p] = idx[j - 1] if (j > 0 or closed) else p
            nxt[p] = idx[(j + 1) % n] if (j < n - 1 or closed) else p
    on = np.flatnonzero(prev >= 0)
    iso = np.flatnonzero(prev < 0)
    return {"point": np.concatenate([on, iso, iso]).astype(np.intp), "prev": prev[on].astype(np.intp),
            "next": nxt[on].astype(np.intp), "isolated": iso.astype(np.intp)}


def _profiles(image, z, rot, rows, k, length):
    """Normalised derivative profiles at offsets ``-k..k`` of every row.

    Parameters
    ----------
    image : (H, W) float32
    z : (N,) complex
        Landmarks as ``x + iy`` on `image`.
    rot : complex
        Unit rotation of the pose (the isolated points' axes).
    rows : dict
        From :func:`profile_rows`.
    k : int
        Search offsets ``-k..k``.
    length : int
        Derivatives per profile.

    Returns
    -------
    profiles : (R, 2k+1, length) ndarray
    normals : (R,) complex
        Unit sampling direction of each row.
    """
    from . import profile_search

    z = np.ascontiguousarray(z, dtype=np.complex128)
    normals = profile_search.row_normals(z, complex(rot), rows["point"], rows["prev"], rows["next"],
                                         len(rows["isolated"]))
    # samples at half-integer offsets -half+1/2 .. half-1/2: the derivatives fall on integers
    samples = profile_search.sample_strips(image, z[rows["point"]], normals, k + (length + 1) // 2)
    return normalised_profiles(samples, length), normals


@functools.lru_cache(maxsize=64)
def _window_index(n_win, length):
    return np.arange(n_win)[:, None] + np.arange(length)


def normalised_profiles(samples, length):
    """Normalised derivative profiles from strips of samples.

    Parameters
    ----------
    samples : (R, S) array
        Gray levels along each row's direction, one pixel apart.
    length : int
        Derivatives per profile (`profile_length`).

    Returns
    -------
    (R, S - length, length) ndarray
        Every window of `length` consecutive derivatives ``g[j+1] - g[j]``,
        divided by the sum of its absolute values (zero for a flat window).
    """
    samples = np.asarray(samples, dtype=np.float64)
    g = samples[:, 1:] - samples[:, :-1]
    win = g[:, _window_index(g.shape[1] - length + 1, length)]
    norm = np.abs(win).sum(axis=2, keepdims=True)
    return win / np.maximum(norm, _TINY)


def _chi2_bound(quantile, k):
    """``sqrt(chi2.ppf(quantile, k))``."""
    from scipy.special import gammaincinv

    return float(np.sqrt(2.0 * gammaincinv(0.5 * k, quantile))) if k > 0 else 0.0


#: A start far smaller than the model's face is enlarged at most this much
#: (its fit is then poor, but bounded in memory and time).
MAX_ENLARGEMENT = 4.0


def _crop_pyramid(image, shape, f, pad, n_levels, name="image"):
    """Crop `image` around `shape` (+ `pad` pixels), scale it by about `f`, build the pyramid.

    Only the crop is converted to gray (:func:`~aam.validation.as_gray`): a
    fit reads the pixels it uses and no others. Large reductions go through
    ``cv2.pyrDown`` first (fast and anti-aliased), the rest is a bilinear
    ``cv2.resize``. Returns the levels (finest first) and the map of the
    finest level: a point ``p`` of the image is at ``(p * scale + shift) /
    2**l`` on level ``l``.
    """
    h, w = check_image(image, name)
    lo, hi = shape.min(axis=0) - pad, shape.max(axis=0) + pad
    x0, y0 = int(max(0, np.floor(lo[0]))), int(max(0, np.floor(lo[1])))
    x1, y1 = int(min(w, np.ceil(hi[0]) + 1)), int(min(h, np.ceil(hi[1]) + 1))
    if x1 - x0 < 4 or y1 - y0 < 4:      # shape (almost) off the image, or a dot: keep all of it, unenlarged
        x0, y0, x1, y1 = 0, 0, w, h
        f = min(f, 1.0)
    f = min(f, MAX_ENLARGEMENT)
    crop = as_gray(image[y0:y1, x0:x1], name)
    scale, shift = 1.0, -np.array([x0, y0], dtype=np.float64)
    while f < 0.75 and min(crop.shape) >= 8:
        crop = cv2.pyrDown(crop)
        f, scale, shift = 2.0 * f, 0.5 * scale, 0.5 * shift
    if abs(f - 1.0) > 1e-3 and min(crop.shape) * f >= 4:
        crop = cv2.resize(crop, (0, 0), fx=f, fy=f, interpolation=cv2.INTER_LINEAR)
        scale, shift = scale * f, (shift + 0.5) * f - 0.5
    pyramid = [np.ascontiguousarray(crop)]
    for _ in range(1, n_levels):
        if min(pyramid[-1].shape) < 2:
            pyramid.append(pyramid[-1])
        else:
            pyramid.append(cv2.pyrDown(pyramid[-1]))
    return pyramid, scale, shift


def _shape_scale(mean, points):
    a, b, _, _ = _fit_similarity(mean, points)
    return float(np.hypot(a, b))


def _check_box(box):
    try:
        b = np.asarray(box, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ShapeError(f"box: expected (x, y, w, h), got {box!r}") from None
    if b.shape != (4,):
        raise ShapeError(f"box: expected (x, y, w, h), got {box!r}")
    if not (np.all(np.isfinite(b)) and b[2] > 0 and b[3] > 0):
        raise ShapeError(f"box: width and height must be positive and finite, got {b.tolist()}")
    return b


# ---------------------------------------------------------------------------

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

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")            # doctest: +SKIP
    >>> asm = ASM.train(data.images, data.shapes)                   # doctest: +SKIP
    >>> result = asm.fit(image, box=(60, 70, 120, 130))             # doctest: +SKIP
    >>> result.points.shape                                         # doctest: +SKIP
    (68, 2)
    """

    kind = "ASM"

    def __init__(self, shape_model, profile_means, profile_icovs, profile_length, search_length,
                 reference_scale, meta=None):
        self.shape_model = shape_model
        self.profile_means = [np.ascontiguousarray(m, dtype=np.float64) for m in profile_means]
        self.profile_icovs = [np.ascontiguousarray(s, dtype=np.float64) for s in profile_icovs]
        self.profile_length = int(profile_length)
        self.search_length = int(search_length)
        self.reference_scale = float(reference_scale)
        self.meta = dict(meta or {})
        n = shape_model.n_points
        contours = shape_model.contours or default_contours(n)
        self._rows = profile_rows(contours, n)
        sm = shape_model
        self._mean_c = sm.mean[:, 0] + 1j * sm.mean[:, 1]
        self._modes = np.ascontiguousarray(sm.pca.components, dtype=np.float64)   # (K, 2N) orthonormal
        self._sigmas = np.ascontiguousarray(sm.sigmas, dtype=np.float64)
        # the box hypotheses: their coordinates, and their shapes centred with a
        # landmark box of unit width + height
        self._start_coords = np.zeros((len(FIRST_MODE_STARTS), sm.n_modes))
        self._start_coords[:, :1] = np.array(FIRST_MODE_STARTS)[:, None]
        self._mode_starts = []
        for c in self._start_coords:
            shape = sm.instance(c)
            lo, hi = shape.min(axis=0), shape.max(axis=0)
            self._mode_starts.append((shape - 0.5 * (lo + hi)) / max(np.sum(hi - lo), _TINY))
        self.shape_bound = _chi2_bound(float(self.meta.get("shape_quantile", 0.99)), sm.n_modes)
        self.noise = float(self.meta.get("noise", 1.0))

    # -- training ---------------------------------------------------------
    @classmethod
    def train(cls, images, shapes, levels=4, profile_length=13, search_length=3, contours=None,
              n_shape_modes=None, shape_variance=0.98, face_size=150.0, regularisation=0.05,
              shape_quantile=0.99, noise=8.0):
        """Train an ASM from images and their landmarks.

        Parameters
        ----------
        images : sequence of ndarray
            As OpenCV loads them (gray or BGR, uint8 or float).
        shapes : sequence of (N, 2) array_like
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

        Returns
        -------
        ASM
        """
        start = time.perf_counter()
        images, shapes = check_training_set(images, shapes)
        n = len(shapes[0])
        levels, profile_length, search_length = int(levels), int(profile_length), int(search_length)
        if levels < 1:
            raise ValueError(f"levels: must be >= 1, got {levels}")
        if profile_length < 1 or profile_length % 2 == 0:
            raise ValueError(f"profile_length: must be a positive odd number, got {profile_length}")
        if search_length < 1:
            raise ValueError(f"search_length: must be >= 1, got {search_length}")
        if not regularisation >= 0:
            raise ValueError(f"regularisation: must be >= 0, got {regularisation}")
        if not 0 < shape_quantile < 1:
            raise ValueError(f"shape_quantile: must be in (0, 1), got {shape_quantile}")
        contours = validate_contours(default_contours(n) if contours is None else contours, n)
        shape_model = ShapeModel.train(shapes, n_modes=n_shape_modes, variance=shape_variance,
                                       contours=contours)
        mean = shape_model.mean
        grays = [as_gray(im, name=f"images[{i}]") for i, im in enumerate(images)]
        scales = np.array([_shape_scale(mean, s) for s in shapes])
        if face_size is None:
            reference_scale = float(np.median(scales))
        elif face_size > 0:
            sizes = np.array([face_size_of(s) for s in shapes])
            reference_scale = float(face_size * np.median(scales / np.maximum(sizes, _TINY)))
        else:
            raise ValueError(f"face_size: must be > 0 or None, got {face_size}")
        rows = profile_rows(contours, n)
        half = (profile_length + 1) // 2                  # samples either side
        pad_ref = (half + 2) * 2 ** (levels - 1)

        profiles = [[] for _ in range(levels)]
        for g, s, scale in zip(grays, shapes, scales):
            f = reference_scale / scale
            pyramid, f, shift = _crop_pyramid(g, s, f, pad_ref / f, levels)
            a, b, _, _ = _fit_similarity(mean, s)
            rot = complex(a, b) / np.hypot(a, b)
            x = s * f + shift
            z = x[:, 0] + 1j * x[:, 1]
            for lv in range(levels):
                g_lv, _ = _profiles(pyramid[lv], z / 2 ** lv, rot, rows, 0, profile_length)
                profiles[lv].append(g_lv[:, 0])
        means, icovs = [], []
        eye = np.eye(profile_length)
        for lv in range(levels):
            p = np.stack(profiles[lv], axis=1)            # (R, M, L)
            m = p.mean(axis=1)
            d = p - m[:, None]
            cov = np.einsum("rmi,rmj->rij", d, d) / max(1, p.shape[1] - 1)
            lam = regularisation * np.trace(cov, axis1=1, axis2=2) / profile_length + 1e-6
            icovs.append(np.linalg.inv(cov + lam[:, None, None] * eye))
            means.append(m)
        meta = {
            "n_training_images": len(images),
            "training_seconds": round(time.perf_counter() - start, 3),
            "regularisation": float(regularisation),
            "shape_quantile": float(shape_quantile),
            "noise": float(noise),
            "box_init": {"landmarks": box_relation(mean, shapes, [bounding_box(s) for s in shapes])},
        }
        return cls(shape_model, means, icovs, profile_length, search_length, reference_scale, meta)

    # -- properties -------------------------------------------------------
    @property
    def n_points(self):
        return self.shape_model.n_points

    @property
    def n_levels(self):
        return len(self.profile_means)

    @property
    def contours(self):
        return self.shape_model.contours

    def __repr__(self):
        return (f"ASM(n_points={self.n_points}, shape_modes={self.shape_model.n_modes}, "
                f"levels={self.n_levels}, profile_length={self.profile_length}, "
                f"search_length={self.search_length}, reference_scale={self.reference_scale:.1f})")

    def shape_from_box(self, box, kind="landmarks"):
        """The mean shape placed in a landmark box ``(x, y, w, h)`` as training learnt it.

        `kind` is accepted for symmetry with :meth:`aam.AAM.shape_from_box`;
        an ASM learns the landmark-box relation only.
        """
        if kind != "landmarks":
            raise AAMError(f"box: the ASM has no {kind!r} box relation (only 'landmarks')")
        box = _check_box(box)
        return shape_in_box(self.shape_model.mean, box, self.meta["box_init"]["landmarks"])

    # -- shape model, lean -------------------------------------------------
    def _fit_shape(self, target, c, w, shrink, n_alt=1):
        """Pose ``(a, t)`` and coordinates explaining complex points `target`, from `c`.

        The pose is the `w`-weighted similarity. Given it, the coordinates are
        the MAP estimate under a Gaussian prior: with orthonormal modes,
        ``c_k = shrink_k e_k . (local - mean)`` where ``shrink_k = sigma_k /
        (sigma_k^2 + rho)`` (`rho`: landmark noise variance in the model frame;
        0 gives plain least squares). Then ``c`` is scaled back inside the
        chi-square ball ``|c| <= shape_bound`` (the Mahalanobis clamp).
        Returns ``c, a, t`` and the shape ``a shape(c) + t``.
        """
        from . import profile_search

        K = len(c)
        return profile_search.fit_shape(np.ascontiguousarray(target, dtype=np.complex128),
                                        np.ascontiguousarray(w, dtype=np.float64),
                                        np.asarray(c, dtype=np.float64), self._mean_c, self._modes[:K],
                                        self._sigmas[:K], np.asarray(shrink, dtype=np.float64),
                                        self.shape_bound, int(n_alt))

    # -- fitting ----------------------------------------------------------
    def start_shapes(self, box, n_starts=3):
        """Start shapes for a landmark box, one per hypothesis of the search.

        The first is the mean placed as training learnt (:meth:`shape_from_box`).
        The others move along the first shape mode (``c_1`` from
        :data:`FIRST_MODE_STARTS`: -1.5, +1.5, -3, +3 sigmas; on faces, the
        turn of the head), each scaled and centred so
        that its landmark box has the first one's centre and size (mean of
        width and height): a turned face fills its box differently from a
        frontal one, and the box, not the mean's pose, is what the caller
        knows.
        """
        first = self.shape_from_box(box)
        lo, hi = first.min(axis=0), first.max(axis=0)
        size, centre = np.sum(hi - lo), 0.5 * (lo + hi)
        return [first] + [unit * size + centre for unit in self._mode_starts[1:max(1, int(n_starts))]]

    def fit(self, image, box=None, initial_shape=None, criteria=None, keep_history=True,
            method="asm", n_shape=None, n_starts=3):
        """Search the image for the shape, coarse to fine.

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
            OpenCV-style termination per level. A level also stops when
            fewer than 10% of the landmarks want to move by more than half
            the search range (Cootes et al.). `eps`: mean landmark motion in
            pixels of the level. Default :data:`DEFAULT_ASM_CRITERIA`.
        keep_history : bool
            Record the landmarks after every iteration (of the hypothesis kept).
        method : {"asm"}
            Accepted for symmetry with :meth:`aam.AAM.fit`.
        n_shape : int or sequence of int, optional
            At most this many shape modes per level (coarse to fine); all by default.
        n_starts : int, 1 to 5
            Hypotheses from a box (:meth:`start_shapes`). Each is searched
            on the coarsest level, and the one whose profiles match best
            there goes on alone.

        Returns
        -------
        FitResult
            ``params["appearance"]`` is empty; ``residual`` is the mean profile
            Mahalanobis distance at the final shape (finest level).
        """
        from . import profile_search

        t_start = time.perf_counter()
        if method != "asm":
            raise ValueError(f"method: an ASM fits with 'asm' only, got {method!r}")
        if not 1 <= int(n_starts) <= len(self._start_coords):
            raise ValueError(f"n_starts: must be 1 to {len(self._start_coords)}, got {n_starts!r}")
        max_iter, eps = parse_criteria(DEFAULT_ASM_CRITERIA if criteria is None else criteria)
        check_image(image)
        if initial_shape is not None:
            start = as_points(initial_shape, n_points=self.n_points, name="initial_shape", spread=True)
            starts = [start]
        elif box is not None:
            starts = self.start_shapes(box, n_starts)
            start = starts[0]
        else:
            raise ValueError("fit: give a box=(x, y, w, h) or an initial_shape")
        n_levels, k, L = self.n_levels, self.search_length, self.profile_length
        K = self.shape_model.n_modes
        caps = self._mode_caps(n_shape)

        n = self.n_points
        uniform = np.full(n, 1.0 / n)
        scale0 = abs(profile_search.similarity(self._mean_c, start[:, 0] + 1j * start[:, 1], uniform)[0])
        f = self.reference_scale / scale0
        half = k + (L + 1) // 2
        # room for the coarsest level's strips; beyond half their reach the edge is replicated,
        # which cost no accuracy (IMM, cross-validated) and saves reading most of a large image
        pad = 0.15 * np.ptp(start, axis=0).max() + 0.5 * (half + 2) * 2 ** (n_levels - 1) / f
        pyramid, f, shift = _crop_pyramid(image, start, f, pad, n_levels)
        shift_c = complex(shift[0], shift[1])

        def to_image(z, lv):
            p = (z * 2 ** lv - shift_c) / f
            return np.stack([p.real, p.imag], axis=1)

        top = n_levels - 1
        rows = self._rows
        point, prev, nxt, n_iso = rows["point"], rows["prev"], rows["next"], len(rows["isolated"])
        sig = self._sigmas
        path, level_costs = np.empty((max_iter, n), dtype=np.complex128), np.empty(max_iter)

        def run_level(h, lv):
            """Iterate hypothesis `h` (a dict of its state) on level `lv`."""
            cap = caps[top - lv]
            rho = self.noise * (2 ** lv / self.reference_scale) ** 2
            shrink = sig[:cap] / (sig[:cap] ** 2 + rho)
            c = h["c"]
            c = c[:cap].copy() if cap <= len(c) else np.concatenate([c, np.zeros(cap - len(c))])
            scale_range = np.array([0.125, 8.0]) * self.reference_scale / 2 ** lv
            c, a, t, z, it_done, status = profile_search.search_level(
                pyramid[lv], h["z"], c, h["a"], h["t"], point, prev, nxt, n_iso, k,
                self.profile_means[lv], self.profile_icovs[lv], self._mean_c, self._modes[:cap], sig[:cap],
                shrink, self.shape_bound, max_iter, eps, scale_range, path, level_costs)
            h.update(c=c, a=a, t=t, z=z, status=profile_search.STATUS_NAMES[status])
            h["n_iter"].append(it_done)
            h["costs"].extend(level_costs[:it_done].tolist())
            if keep_history:
                done = it_done - (status == profile_search.DIVERGED)
                h["history"].extend(to_image(p, lv) for p in path[:done])

        hypotheses = []
        for s0 in starts:
            x0 = (s0 * f + shift) / 2 ** top
            z = x0[:, 0] + 1j * x0[:, 1]
            if initial_shape is not None:
                c, a, t, z = self._fit_shape(z, np.zeros(K), uniform, 1.0 / sig, n_alt=5)
            else:
                c = self._start_coords[len(hypotheses)].copy()
                model = profile_search.model_points(self._mean_c, self._modes, sig, c)
                a, t = profile_search.similarity(model, z, uniform)
                z = a * model + t
            hypotheses.append({"c": c, "a": a, "t": t, "z": z, "costs": [], "n_iter": [], "status": "max_iter",
                               "history": [s0.copy()] if keep_history else []})
        for lv in range(top, -1, -1):
            for h in hypotheses:
                run_level(h, lv)
            if len(hypotheses) > 1:
                # keep the hypothesis whose profiles match best (mean Mahalanobis distance, last iteration)
                score = [h["costs"][-1] if h["status"] != "diverged" else np.inf for h in hypotheses]
                hypotheses = [hypotheses[int(np.argmin(score))]]
            if hypotheses[0]["status"] == "diverged":
                break
            if lv > 0:
                for h in hypotheses:
                    h.update(a=2.0 * h["a"], t=2.0 * h["t"], z=2.0 * h["z"])
        h = hypotheses[0]
        c, a, t, z, n_iter = h["c"], h["a"], h["t"], h["z"], h["n_iter"]
        lv_final = top - len(n_iter) + 1
        # residual: the mean profile Mahalanobis distance of staying put, at the final shape
        residual, _ = profile_search.search(pyramid[lv_final], z, a / abs(a), point, prev, nxt, n_iso, k,
                                            self.profile_means[lv_final], self.profile_icovs[lv_final],
                                            np.empty(n, dtype=np.complex128), np.empty(n))
        c_full = np.zeros(K)
        c_full[:len(c)] = c
        s = 2 ** lv_final / f
        t_img = (t * 2 ** lv_final - shift_c) / f
        pose_img = np.array([(a * s).real, (a * s).imag, t_img.real, t_img.imag])
        points = to_image(z, lv_final)        # = the instance of c_full under pose_img
        return FitResult(
            points=points,
            initial_points=start,
            history=h["history"],
            costs=np.array(h["costs"]),
            params={"shape": c_full, "appearance": np.zeros(0), "pose": pose_img},
            n_iter=n_iter,
            converged=h["status"] == "converged",
            status=h["status"],
            time_ms=1e3 * (time.perf_counter() - t_start),
            mahalanobis=float(np.sqrt(c_full @ c_full)),
            residual=residual,
            method="asm",
        )

    def _mode_caps(self, n_shape):
        if n_shape is None:
            n_shape = self.meta.get("n_shape")
        return _per_level(n_shape, self.n_levels, self.shape_model.n_modes, "n_shape")

    # -- files ------------------------------------------------------------
    def save(self, path):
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
    def load(cls, path):
        """Read a model written by :meth:`save`; raises `ModelFileError` naming the file."""
        path = os.fspath(path)
        meta, arrays = read_model_file(path, kind=cls.kind)
        return cls._from_file(path, meta, arrays)

    @classmethod
    def _from_file(cls, path, meta, arrays):
        try:
            n = int(meta["n_points"])
            n_levels = int(meta["n_levels"])
            length = int(meta["profile_length"])
            search = int(meta["search_length"])
            ref = float(meta["reference_scale"])
            training = dict(meta.get("training", {}))
            relation = training["box_init"]["landmarks"]
            if len(relation) != 3 or not np.all(np.isfinite(np.asarray(relation, dtype=np.float64))):
                raise ModelFileError(f"{path}: bad box relation {relation!r}")
            if n < 1 or n_levels < 1 or length < 1 or length % 2 == 0 or search < 1 or not ref > 0:
                raise ModelFileError(f"{path}: bad ASM parameters (n_points={n}, levels={n_levels}, "
                                     f"profile_length={length}, search_length={search}, reference_scale={ref})")
            contours = validate_contours([(tuple(idx), bool(cl)) for idx, cl in meta.get("contours", [])], n)
            shape_model = ShapeModel.from_arrays(arrays, "shape_", contours)
            if shape_model.mean.shape != (n, 2) or shape_model.modes.shape[1:] != (n, 2) \
                    or shape_model.sigmas.shape != (shape_model.n_modes,) or not np.all(shape_model.sigmas > 0):
                raise ModelFileError(f"{path}: shape model does not have {n} points")
            r = len(profile_rows(contours or default_contours(n), n)["point"])
            means, icovs = [], []
            for i in range(n_levels):
                m = np.asarray(arrays[f"level{i}_profile_mean"], dtype=np.float64)
                s = np.asarray(arrays[f"level{i}_profile_icov"], dtype=np.float64)
                if m.shape != (r, length) or s.shape != (r, length, length):
                    raise ModelFileError(f"{path}: level {i} profile model has shapes {m.shape}, {s.shape}; "
                                         f"expected ({r}, {length}) and ({r}, {length}, {length})")
                if not (np.all(np.isfinite(m)) and np.all(np.isfinite(s))):
                    raise ModelFileError(f"{path}: level {i} profile model is not finite")
                means.append(m)
                icovs.append(s)
        except ModelFileError:
            raise
        except (KeyError, TypeError, ValueError, AAMError, IndexError) as exc:
            raise ModelFileError(f"{path}: inconsistent or incomplete ASM model file "
                                 f"({type(exc).__name__}: {exc})") from None
        return cls(shape_model, means, icovs, length, search, ref, training)


def load_asm(path):
    """Load an :class:`ASM` written by :meth:`ASM.save`.

    Raises
    ------
    ModelFileError
        When the file is missing, truncated, of another format version or
        kind, holds pickled objects or is inconsistent.
    """
    return ASM.load(path)
