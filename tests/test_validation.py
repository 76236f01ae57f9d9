"""Image conversion: as_gray_region against as_gray and OpenCV's area resize."""

import cv2
import numpy as np
import pytest

import aam
from aam.validation import as_gray, as_gray_region


@pytest.fixture
def bgr(rng):
    return cv2.GaussianBlur(rng.uniform(0, 255, (70, 90, 3)), (0, 0), 1.5).astype(np.uint8)


def inter_area(gray, block):
    h, w = gray.shape[0] // block, gray.shape[1] // block
    return cv2.resize(gray[:h * block, :w * block], (w, h), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("kind", ["uint8 gray", "BGR", "BGRA", "uint16 gray", "float64 gray", "(H, W, 1)", "mirrored"])
@pytest.mark.parametrize("block", [1, 2, 3, 4])
def test_region_is_the_gray_crop_area_averaged(bgr, kind, block):
    image = {
        "uint8 gray": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY),
        "BGR": bgr,
        "BGRA": cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA),
        "uint16 gray": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.uint16) * 257,
        "float64 gray": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float64) + 0.25,
        "(H, W, 1)": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)[:, :, None],
        "mirrored": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)[:, ::-1],        # not contiguous
    }[kind]
    box = (7, 5, 80, 66)
    out = as_gray_region(image, box, block)
    assert out.dtype == np.float32
    ref = inter_area(as_gray(image[5:66, 7:80]), block)
    np.testing.assert_allclose(out, ref, atol=1e-3)


def test_a_nan_inside_the_region_raises_one_outside_is_not_read(bgr):
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
    gray[60, 5] = np.nan
    assert np.isfinite(as_gray_region(gray, (10, 0, 90, 70), 3)).all()
    for block in (1, 3):
        with pytest.raises(aam.ImageError, match="frame: contains NaN"):
            as_gray_region(gray, (0, 40, 50, 70), block, name="frame")


def test_a_region_smaller_than_a_block_is_refused(bgr):
    with pytest.raises(ValueError, match="smaller than one 4 x 4 block"):
        as_gray_region(bgr, (10, 10, 13, 30), 4)
