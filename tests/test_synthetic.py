"""Tests of aam.synthetic: determinism, geometry, rendering against the landmarks, video, files."""

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from aam import synthetic as S
from aam.errors import AAMError

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "synthetic"

CLEAN = dict(clutter=False, lighting=False, noise_sigma=0.0)


def gray(image):
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)


def polygon_mask(shape, points):
    mask = np.zeros(shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(np.asarray(points) * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    return mask.astype(bool)


def sample(image, x, y):
    return float(cv2.getRectSubPix(image, (1, 1), (float(x), float(y)))[0, 0])


# ---------------------------------------------------------------------------
# stills

def test_groups_cover_the_68_points_in_order():
    idx = [i for r in S.IBUG_68_GROUPS.values() for i in r]
    assert idx == list(range(68))


def test_make_face_is_deterministic():
    a_img, a_pts = S.make_face(11)
    b_img, b_pts = S.make_face(np.random.default_rng(11))
    assert a_img.dtype == np.uint8 and a_img.shape == (256, 256, 3)
    assert a_pts.dtype == np.float64 and a_pts.shape == (68, 2)
    np.testing.assert_array_equal(a_img, b_img)
    np.testing.assert_array_equal(a_pts, b_pts)


def test_different_seeds_differ():
    a_img, a_pts = S.make_face(1)
    b_img, b_pts = S.make_face(2)
    assert np.abs(a_pts - b_pts).max() > 1.0
    assert np.abs(a_img.astype(int) - b_img.astype(int)).mean() > 5.0


@pytest.mark.parametrize("size", [(256, 256), (320, 240), (200, 300)])
def test_points_finite_inside_and_face_sized(size):
    w, h = size
    for seed in range(15):
        img, pts = S.make_face(seed, image_size=size)
        assert img.shape == (h, w, 3)
        assert np.all(np.isfinite(pts))
        assert pts[:, 0].min() >= 0 and pts[:, 0].max() <= w - 1
        assert pts[:, 1].min() >= 0 and pts[:, 1].max() <= h - 1
        width = np.hypot(*(pts[16] - pts[0]))
        assert 0.42 * min(w, h) <= width <= 0.59 * min(w, h)
        if size == (256, 256):
            assert 105 <= width <= 152


def test_points_survive_one_based_text_exactly():
    _, pts = S.make_face(3)
    assert np.all(pts * 2.0 ** 20 == np.round(pts * 2.0 ** 20))
    back = np.array([[float(repr(float(x + 1.0))) - 1.0 for x in row] for row in pts])
    np.testing.assert_array_equal(back, pts)


def test_face_shape_geometry():
    p = S.face_shape()
    assert p[16, 0] - p[0, 0] == pytest.approx(1.0)
    # the mean neutral face is left-right symmetric about x = 0
    mirror = np.array([16 - i for i in range(17)] + list(range(26, 16, -1)) + [27, 28, 29, 30]
                      + [35, 34, 33, 32, 31] + [45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40]
                      + [54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55] + [64, 63, 62, 61, 60, 67, 66, 65])
    np.testing.assert_allclose(p[mirror] * [-1, 1], p, atol=1e-6)
    # contour order of the markup: jaw left to right, chin lowest, brows above eyes above nose above mouth
    assert np.all(np.diff(p[0:17, 0]) > 0) and np.argmax(p[:, 1]) == 8
    assert p[17:27, 1].max() < p[36:48, 1].min() < p[30, 1] < p[48:68, 1].min()
    assert p[36, 0] < p[39, 0] < p[42, 0] < p[45, 0]
    # a pose is a similarity of the canonical shape
    pose = S.Pose(angle=12.0, scale=130.0, tx=120.0, ty=131.0)
    q = S.face_shape(pose=pose)
    th = np.radians(12.0)
    rot = 130.0 * np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    np.testing.assert_allclose(q, p @ rot.T + [120.0, 131.0], atol=2e-4)   # p is rounded to 2**-20
    d = q[16] - q[0]
    assert np.degrees(np.arctan2(-d[1], d[0])) == pytest.approx(12.0)      # counter-clockwise on screen


def test_expression_moves_the_right_points():
    ident = S.sample_identity(5)
    neutral = S.face_shape(ident, S.Expression())
    opened = S.face_shape(ident, S.Expression(mouth_open=1.0))
    assert opened[66, 1] - opened[62, 1] > 0.1          # lips apart
    np.testing.assert_array_equal(neutral[66], neutral[62])   # closed: inner lips touch
    np.testing.assert_array_equal(opened[17:48], neutral[17:48])
    blink = S.face_shape(ident, S.Expression(eye_open=0.0))
    assert blink[41, 1] - blink[37, 1] < 0.3 * (neutral[41, 1] - neutral[37, 1])
    raised = S.face_shape(ident, S.Expression(brow_raise=1.0))
    assert np.all(raised[17:27, 1] < neutral[17:27, 1] - 0.02)
    smile = S.face_shape(ident, S.Expression(smile=1.0))
    assert smile[48, 1] < neutral[48, 1] - 0.03 and smile[54, 1] < neutral[54, 1] - 0.03


def test_fixed_parts_are_used_and_options_keep_geometry():
    ident, expr = S.sample_identity(1), S.Expression(mouth_open=0.5)
    pose = S.Pose(0.0, 120.0, 128.0, 128.0)
    img, pts = S.make_face(4, identity=ident, expression=expr, pose=pose)
    np.testing.assert_array_equal(pts, S.face_shape(ident, expr, pose))
    # fixing the identity leaves the drawn pose / expression as they were
    _, free = S.make_face(9)
    _, fixed = S.make_face(9, identity=S.Identity())
    _, other = S.make_face(9, noise_sigma=0, clutter=False)
    np.testing.assert_array_equal(free, other)
    assert np.abs(free - fixed).max() > 0.5
    assert np.hypot(*(fixed[16] - fixed[0])) == pytest.approx(np.hypot(*(free[16] - free[0])))


def test_eye_dark_centroid_on_eye_landmarks():
    for seed in range(12):
        rng = np.random.default_rng(seed)
        ident = S.sample_identity(rng)
        pose = S.sample_pose(rng, (256, 256))
        pts = S.face_shape(ident, S.Expression(), pose)
        g = gray(S.render_face(pts, ident, (256, 256), seed, **CLEAN))
        for idx in (S.IBUG_68_GROUPS["right_eye"], S.IBUG_68_GROUPS["left_eye"]):
            eye = pts[list(idx)]
            ys, xs = np.nonzero(polygon_mask(g.shape, eye))
            w = np.clip(150.0 - g[ys, xs], 0, None)
            assert w.sum() > 0
            centroid = np.array([np.sum(w * xs), np.sum(w * ys)]) / w.sum()
            assert np.hypot(*(centroid - eye.mean(axis=0))) < 1.5
            # white sclera is there too: the eye is bright at its corners' inner side
            assert g[ys, xs].max() > 180


def test_open_mouth_interior_is_darker_than_skin():
    for seed in range(8):
        rng = np.random.default_rng(seed)
        ident = S.sample_identity(rng)
        pts = S.face_shape(ident, S.Expression(mouth_open=0.8), S.sample_pose(rng, (256, 256)))
        g = gray(S.render_face(pts, ident, (256, 256), seed, **CLEAN))
        inside = g[polygon_mask(g.shape, pts[60:68])].mean()
        cheek = 0.5 * (pts[3] + pts[31])                 # between the jaw and the nose
        skin = g[int(round(cheek[1])) - 2:int(round(cheek[1])) + 3,
                 int(round(cheek[0])) - 2:int(round(cheek[0])) + 3].mean()
        assert inside < 0.7 * skin and inside < 70


def test_jaw_landmarks_lie_on_the_skin_edge():
    """The intensity at each jaw point is half-way between the skin and the background."""
    for seed in range(10):
        rng = np.random.default_rng(seed)
        ident = S.sample_identity(rng)
        pts = S.face_shape(ident, S.Expression(), S.sample_pose(rng, (256, 256)))
        bg = np.full((256, 256, 3), 0 if np.mean(ident.skin) > 110 else 255, np.uint8)
        g = gray(S.render_face(pts, ident, (256, 256), seed, lighting=False, noise_sigma=0,
                               head=False, background=bg))
        for i in range(2, 15):
            t = pts[i + 1] - pts[i - 1]
            n = np.array([-t[1], t[0]]) / np.hypot(*t)            # points into the face
            inside, outside = sample(g, *(pts[i] + 3 * n)), sample(g, *(pts[i] - 3 * n))
            assert abs(inside - outside) > 60
            at = sample(g, *pts[i])
            assert abs(at - 0.5 * (inside + outside)) < 0.1 * abs(inside - outside)


def test_skin_region_bounding_box_matches_the_landmarks():
    for seed in range(6):
        rng = np.random.default_rng(seed)
        ident = S.sample_identity(rng)
        pose = S.Pose(0.0, rng.uniform(110, 148), 128.0 + rng.uniform(-5, 5), 134.0)
        pts = S.face_shape(ident, S.sample_expression(rng), pose)
        bg = np.zeros((256, 256, 3), np.uint8)
        img = S.render_face(pts, ident, (256, 256), seed, lighting=False, noise_sigma=0, head=False,
                            background=bg)
        ys, xs = np.nonzero(img.max(axis=2) > 20)
        jaw = pts[0:17]
        assert abs(xs.min() - jaw[:, 0].min()) <= 1.5
        assert abs(xs.max() - jaw[:, 0].max()) <= 1.5
        assert abs(ys.max() - jaw[:, 1].max()) <= 1.5
        brow_top = pts[17:27, 1].min()
        assert brow_top - 0.5 * pose.scale < ys.min() < brow_top - 0.1 * pose.scale      # the forehead
        assert ys.min() < pts[:, 1].min()


def _procrustes(shapes, iters=10):
    x = shapes - shapes.mean(axis=1, keepdims=True)
    x /= np.linalg.norm(x, axis=(1, 2), keepdims=True)
    ref = x[0]
    for _ in range(iters):
        out = []
        for s in x:                                     # rotation taking s onto ref
            u, _, vt = np.linalg.svd(s.T @ ref)
            r = u @ vt
            if np.linalg.det(r) < 0:
                u[:, -1] *= -1
                r = u @ vt
            a = s @ r
            out.append(a / np.sum(a * ref))             # tangent-space scaling
        x = np.array(out)
        ref = x.mean(axis=0)
        ref /= np.linalg.norm(ref)
    return x


def test_pca_of_many_faces_has_several_real_modes():
    rng = np.random.default_rng(0)
    shapes = np.array([S.face_shape(S.sample_identity(rng), S.sample_expression(rng),
                                    S.sample_pose(rng, (256, 256))) for _ in range(200)])
    aligned = _procrustes(shapes).reshape(200, -1)
    var = np.linalg.svd(aligned - aligned.mean(axis=0), compute_uv=False) ** 2
    ratio = var / var.sum()
    assert np.sum(ratio > 0.01) >= 4
    assert ratio[0] < 0.6


def test_render_options_change_what_they_should():
    base = dict(rng=5)
    full, pts = S.make_face(**base)
    quiet, pts2 = S.make_face(**base, noise_sigma=0)
    np.testing.assert_array_equal(pts, pts2)
    d = full.astype(float) - quiet.astype(float)
    assert 2.0 < d.std() < 4.0 and abs(d.mean()) < 0.3          # sigma 3 noise, nothing else
    flat, _ = S.make_face(**base, **CLEAN)
    corner = flat[:20, :20].reshape(-1, 3)                       # the face is never there
    assert corner.std(axis=0).max() < 0.5
    cluttered, _ = S.make_face(**base, lighting=False, noise_sigma=0)
    assert cluttered.reshape(-1, 3).std(axis=0).max() > 10
    unlit, _ = S.make_face(**base, clutter=False, noise_sigma=0, lighting=True)
    g = gray(unlit)[:20, :20]
    assert g.std() > 0.2 or abs(g.mean() - gray(flat)[:20, :20].mean()) > 1     # gain / bias applied
    unblurred, _ = S.make_face(**base, **CLEAN, blur_sigma=0)
    grad = lambda im: np.abs(np.diff(gray(im), axis=1)).max()  # noqa: E731
    assert grad(unblurred) > grad(flat)


def test_make_dataset_is_a_prefix_and_deterministic():
    imgs, shapes = S.make_dataset(3, seed=4)
    more, more_shapes = S.make_dataset(5, seed=4)
    assert len(imgs) == 3 and len(more) == 5
    for a, b, p, q in zip(imgs, more, shapes, more_shapes):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(p, q)
    _, other = S.make_dataset(3, seed=5)
    assert np.abs(other[0] - shapes[0]).max() > 0.5


def test_write_dataset_files_round_trip(tmp_path):
    from aam.landmarks import read_pts

    paths = S.write_dataset(tmp_path / "new" / "dir", 3, seed=2, image_format="png")
    assert [os.path.basename(p) for p in paths] == ["face_0000.png", "face_0001.png", "face_0002.png"]
    images, shapes = S.make_dataset(3, seed=2)
    for p, img, pts in zip(paths, images, shapes):
        np.testing.assert_array_equal(cv2.imread(p), img)
        np.testing.assert_array_equal(read_pts(p[:-4] + ".pts"), pts)
        text = Path(p[:-4] + ".pts").read_text().splitlines()
        assert text[:3] == ["version: 1", "n_points: 68", "{"] and text[-1] == "}"
        first = [float(v) for v in text[3].split()]
        assert first == [pts[0, 0] + 1.0, pts[0, 1] + 1.0]
    jpgs = S.write_dataset(tmp_path / "j", 1, seed=2, prefix="x")
    assert os.path.basename(jpgs[0]) == "x_0000.jpg"


def test_bad_arguments_raise_clear_errors(tmp_path):
    with pytest.raises(S.SyntheticError, match="image_size"):
        S.make_face(0, image_size=(10, 256))
    with pytest.raises(ValueError, match="n"):
        S.make_dataset(-1)
    with pytest.raises(AAMError, match="image_format"):
        S.write_dataset(tmp_path, 1, image_format="gif")
    with pytest.raises(ValueError, match="points"):
        S.render_face(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="jump_at"):
        S.make_video(20, jump_at=25, lazy=True)


# ---------------------------------------------------------------------------
# video

@pytest.fixture(scope="module")
def video():
    return S.make_video(60, seed=3, jump_at=30, no_face=(45, 50))


def test_video_frames_and_ground_truth(video):
    assert len(video) == 60 and len(video.frames) == 60
    assert all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in video.frames)
    assert video.points.shape == (60, 68, 2) and video.points.dtype == np.float64
    present = np.ones(60, bool)
    present[45:50] = False
    np.testing.assert_array_equal(video.face_present, present)
    assert np.all(np.isnan(video.points[~present]))
    assert np.all(np.isfinite(video.points[present]))
    inside = video.points[present]
    assert inside[..., 0].min() >= 0 and inside[..., 0].max() <= 319
    assert inside[..., 1].min() >= 0 and inside[..., 1].max() <= 239


def test_video_jump_is_the_only_large_step(video):
    steps = np.linalg.norm(np.diff(video.points, axis=0), axis=2).mean(axis=1)   # NaN near no-face
    jump = 29                                           # between frame 29 and frame 30
    assert steps[jump] > 0.2 * 240
    others = np.delete(steps, jump)
    others = others[np.isfinite(others)]
    assert others.size == 59 - 1 - 6 and others.max() < 3.0
    # the trajectory does move: talking mouth, head motion
    assert np.nanmax(np.linalg.norm(np.diff(video.points[:29], axis=0), axis=2)) > 0.5


def test_video_no_face_frames_show_the_background(video):
    face = gray(video.frames[44])
    empty = gray(video.frames[46])
    pts = video.points[44]
    c = pts.mean(axis=0).round().astype(int)
    patch = (slice(c[1] - 10, c[1] + 10), slice(c[0] - 10, c[0] + 10))
    assert np.abs(face[patch] - empty[patch]).mean() > 10
    # the background around is (nearly) the same: the clutter only pans slowly
    assert np.abs(face[:30, :30] - empty[:30, :30]).mean() < 8


def test_video_is_deterministic_and_lazy_matches(video):
    again = S.make_video(60, seed=3, jump_at=30, no_face=(45, 50), lazy=True)
    np.testing.assert_array_equal(again.points, video.points)
    for t in (0, 30, 47, 59):
        np.testing.assert_array_equal(again.frames[t], video.frames[t])
    assert len(again.frames[10:13]) == 3
    identity_frames = [np.array_equal(video.frames[t], video.frames[t + 1]) for t in range(10)]
    assert not any(identity_frames)                     # fresh noise and motion every frame


def test_default_video_events():
    v = S.make_video(lazy=True)
    assert len(v) == 300 and v.image_size == (320, 240)
    assert v.jump_at == (150,) and v.no_face == ((220, 230),)
    assert np.flatnonzero(~v.face_present).tolist() == list(range(220, 230))
    steps = np.linalg.norm(np.diff(v.points, axis=0), axis=2).mean(axis=1)
    assert np.nanargmax(steps) == 149


def test_write_video_round_trip(tmp_path, video):
    small = S.make_video(12, seed=1, jump_at=6, no_face=(9, 10))
    for name in ("clip.avi", "clip.mp4"):
        try:
            path, gt = S.write_video(tmp_path / name, small)
        except AAMError as exc:                        # no codec in this OpenCV build
            pytest.skip(str(exc))
        cap = cv2.VideoCapture(path)
        frames = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(f)
        cap.release()
        assert len(frames) == 12 and frames[0].shape == (240, 320, 3)
        assert np.abs(frames[3].astype(float) - small.frames[3]).mean() < 12
        assert gt == str(tmp_path / "clip_gt.npz")
        with np.load(gt, allow_pickle=False) as z:
            np.testing.assert_array_equal(z["points"], small.points)
            np.testing.assert_array_equal(z["face_present"], small.face_present)
            assert float(z["fps"]) == 25.0 and z["image_size"].tolist() == [320, 240]
    with pytest.raises(AAMError, match="extension"):
        S.write_video(tmp_path / "clip.gif", small)


# ---------------------------------------------------------------------------
# the committed data set

@pytest.mark.parametrize("part,n,seed", [("train", 60, 0), ("test", 20, 1)])
def test_committed_data_is_reproduced(tmp_path, part, n, seed):
    folder = DATA / part
    names = sorted(os.listdir(folder))
    images = [f for f in names if f.endswith(".jpg")]
    assert images == [f"face_{i:04d}.jpg" for i in range(n)]
    assert sorted(f for f in names if f.endswith(".pts")) == [f"face_{i:04d}.pts" for i in range(n)]
    fresh = S.write_dataset(tmp_path, n, seed=seed)
    for path in fresh:
        name = os.path.basename(path)
        stem = name[:-4]
        assert (folder / f"{stem}.pts").read_text() == Path(path[:-4] + ".pts").read_text()
        old = cv2.imread(str(folder / name)).astype(np.int16)
        new = cv2.imread(path).astype(np.int16)
        diff = np.abs(old - new)
        assert diff.mean() < 0.25 and diff.max() <= 20     # JPEG: allow another OpenCV build


def test_committed_data_readme_and_size():
    readme = (DATA / "README.md").read_text()
    assert "aam synth data/synthetic/train --n 60 --seed 0" in readme
    assert "aam synth data/synthetic/test --n 20 --seed 1" in readme
    total = sum(f.stat().st_size for f in DATA.rglob("*") if f.is_file())
    assert total < 3.2e6
