"""Drawing landmarks and fits onto images (OpenCV, BGR uint8)."""

import cv2
import numpy as np

__all__ = ["to_bgr8", "draw_landmarks", "draw_fit", "draw_label"]

GREEN, RED, YELLOW, CYAN = (60, 220, 60), (60, 60, 235), (0, 220, 255), (230, 200, 40)


def to_bgr8(image):
    """A BGR uint8 copy of a gray/BGR uint8/float image, for drawing."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img.copy()


def draw_landmarks(image, points, contours=None, color=GREEN, radius=None, numbers=False, thickness=1):
    """Draw points (and their contours) onto a BGR uint8 image, in place; returns it."""
    pts = np.asarray(points, dtype=np.float64)
    h, w = image.shape[:2]
    if radius is None:
        radius = max(1, int(round(max(h, w) / 300)))
    shift = 4
    fixed = np.round(pts * (1 << shift)).astype(np.int32)
    for idx, closed in contours or []:
        poly = fixed[list(idx)]
        cv2.polylines(image, [poly], bool(closed), color, thickness, cv2.LINE_AA, shift)
    for i, p in enumerate(fixed):
        cv2.circle(image, (int(p[0]), int(p[1])), radius << shift, color, -1, cv2.LINE_AA, shift)
        if numbers:
            cv2.putText(image, str(i), (int(pts[i, 0]) + 2, int(pts[i, 1]) - 2), cv2.FONT_HERSHEY_SIMPLEX,
                        0.3, color, 1, cv2.LINE_AA)
    return image


def draw_fit(image, result, contours=None, ground_truth=None, label=None):
    """An overlay of a fit: start (yellow), result (green), ground truth (red, if given)."""
    out = to_bgr8(image)
    draw_landmarks(out, result.initial_points, None, YELLOW, radius=1)
    if ground_truth is not None:
        draw_landmarks(out, ground_truth, contours, RED, radius=1)
    draw_landmarks(out, result.points, contours, GREEN)
    return draw_label(out, label or f"{result.method} {result.status} {result.time_ms:.1f} ms")


def draw_label(image, text, colour=(255, 255, 255)):
    """Write `text` in the top-left corner, outlined in black so it reads on any background."""
    cv2.putText(image, text, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return image
