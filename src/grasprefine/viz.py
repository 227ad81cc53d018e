"""Drawing grasps and depth images for people: overlays on the overhead image, viewable depth maps."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from grasprefine.geometry import rect_corners
from grasprefine.types import GraspRect, Outcome

OUTCOME_COLOURS: dict[Outcome, tuple[int, int, int]] = {
    Outcome.LIFTED_STABLE: (40, 200, 60),
    Outcome.LIFTED_ROTATED: (240, 200, 30),
    Outcome.DROPPED: (250, 120, 20),
    Outcome.NO_LIFT: (220, 40, 40),
}
"""RGB colour of each outcome in overlays."""


def draw_grasps(
    rgb: np.ndarray,
    rects: Sequence[GraspRect],
    jaw_size_px: float,
    colours: Sequence[tuple[int, int, int]] | None = None,
    numbered: bool = True,
) -> np.ndarray:
    """A copy of ``rgb`` with each rectangle drawn: thin sides along the closing axis, thick jaws, a number."""
    canvas = np.ascontiguousarray(rgb.copy())
    colours = colours or [(30, 144, 255)] * len(rects)
    for index, (rect, colour) in enumerate(zip(rects, colours, strict=True)):
        corners = rect_corners(rect, jaw_size_px) - 0.5  # pixel-corner origin -> OpenCV pixel centres
        points = np.round(corners * 4).astype(np.int32)  # 2 fractional bits for sub-pixel drawing
        for start, end, width in ((0, 1, 3), (1, 2, 1), (2, 3, 3), (3, 0, 1)):
            cv2.line(canvas, tuple(points[start]), tuple(points[end]), colour, width, cv2.LINE_AA, shift=2)
        if numbered:
            label_at = np.round(corners[2] + np.array([3.0, 3.0])).astype(int)
            cv2.putText(canvas, str(index), tuple(label_at), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    return canvas


def depth_to_rgb(depth: np.ndarray) -> np.ndarray:
    """A viewable colour map of a depth image (near: bright), scaled to the depths present."""
    finite = depth[np.isfinite(depth)]
    near, far = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    scaled = (far - depth) / max(far - near, 1e-9)
    grey = np.clip(255 * scaled, 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
