"""Image gradient orientations (Tzimiropoulos et al.): the direction of the gradient at every pixel.

The cosine and sine of the 3x3 Sobel gradient's direction (two channels).
They ignore gradient strength, so they are unchanged by lighting gain and
bias and much less sensitive to identity and background than intensities:
the classical choice that makes AAMs work on faces in the wild.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel

__all__ = ["gradient_orientations"]


@kernel
def gradient_orientations(gray, out):
    """Image gradient orientations: ``(cos, sin)`` of the 3x3 Sobel gradient.

    The gradient of ``cv2.Sobel(gray, cv2.CV_32F, 1, 0)`` / ``(0, 1)``
    (``ksize=3``, border reflected as ``BORDER_REFLECT_101``), divided by its
    magnitude; ``(0, 0)`` where the magnitude is below 1e-3. Each row is
    first combined vertically (the smoothing ``[1, 2, 1]`` and the
    difference ``[-1, 0, 1]`` down the columns), then horizontally, so both
    passes vectorise.

    Parameters
    ----------
    gray : (H, W) float32, C-contiguous, H, W >= 2
    out : (H, W, 2) float32, C-contiguous, output
    """
    height, width = gray.shape
    tiny = np.float32(1e-3)
    two = np.float32(2.0)
    smooth = np.empty(width, np.float32)     # up + 2 mid + down, per column
    diff = np.empty(width, np.float32)       # down - up, per column
    for y in range(height):
        ya = y - 1 if y > 0 else 1
        yb = y + 1 if y < height - 1 else height - 2
        up, mid, down = gray[ya], gray[y], gray[yb]
        for x in range(width):
            smooth[x] = up[x] + two * mid[x] + down[x]
            diff[x] = down[x] - up[x]
        row = out[y].reshape(-1)
        for x in range(1, width - 1):                  # the interior, without branches (vectorised)
            gx = smooth[x + 1] - smooth[x - 1]
            gy = diff[x - 1] + two * diff[x] + diff[x + 1]
            square = gx * gx + gy * gy
            inv = np.float32(1.0) / np.sqrt(square) if square >= tiny * tiny else np.float32(0.0)
            row[2 * x], row[2 * x + 1] = gx * inv, gy * inv
        for x in (0, width - 1):                       # the first and last column, reflected
            xa = x - 1 if x > 0 else 1
            xb = x + 1 if x < width - 1 else width - 2
            gx = smooth[xb] - smooth[xa]
            gy = diff[xa] + two * diff[x] + diff[xb]
            square = gx * gx + gy * gy
            inv = np.float32(1.0) / np.sqrt(square) if square >= tiny * tiny else np.float32(0.0)
            row[2 * x], row[2 * x + 1] = gx * inv, gy * inv
