"""The skeleton drawing style, defined once: a polyline through the six centerline samples with
a disc at each sample; the TCP disc in its own colour. Sizes scale with the image height."""

from __future__ import annotations

import cv2
import numpy as np

LINE_RGB = (40, 220, 255)
JOINT_RGB = (255, 255, 255)
TCP_RGB = (255, 60, 60)
LINE_WIDTH_PER_PX = 4 / 224  # line width per image-height pixel (4 px at 224)
JOINT_RADIUS_PER_PX = 5 / 224


def draw_centerline(image: np.ndarray, uv: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """Draw samples ``uv`` (6, 2) pixels onto a copy of ``image`` (H, W, 3) uint8 RGB.
    Points behind the camera (depth <= 0) are not drawn."""
    out = np.ascontiguousarray(image.copy())
    h = out.shape[0]
    width = max(1, round(LINE_WIDTH_PER_PX * h))
    radius = max(2, round(JOINT_RADIUS_PER_PX * h))
    visible = np.ones(len(uv), bool) if depth is None else depth > 0
    shift = 4  # sub-pixel precision for OpenCV drawing
    pts = np.round(np.asarray(uv) * (1 << shift)).astype(np.int64)
    for i in range(len(pts) - 1):
        if visible[i] and visible[i + 1]:
            cv2.line(out, tuple(map(int, pts[i])), tuple(map(int, pts[i + 1])), LINE_RGB, width, cv2.LINE_AA, shift)
    for i, p in enumerate(pts):
        if visible[i]:
            colour = TCP_RGB if i == len(pts) - 1 else JOINT_RGB
            cv2.circle(out, tuple(map(int, p)), radius << shift, colour, -1, cv2.LINE_AA, shift)
    return out
