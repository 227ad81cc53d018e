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

VERDICT_COLOURS: dict[bool, tuple[int, int, int]] = {
    True: OUTCOME_COLOURS[Outcome.LIFTED_STABLE],
    False: OUTCOME_COLOURS[Outcome.NO_LIFT],
}
"""RGB colour of a candidate in overlays by an objective's verdict on it: success or failure."""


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


def crop_box(
    shape: tuple[int, ...], rects: Sequence[GraspRect], mask: np.ndarray | None = None, margin_px: float = 40.0
) -> tuple[int, int, int, int]:
    """``(top, bottom, left, right)`` of the part of an image of ``shape`` holding the object (``mask``) and the
    grasps, each grasp with half its opening and ``margin_px`` pixels around it; the whole image if both are empty."""
    xs: list[float] = [r.x for r in rects]
    ys: list[float] = [r.y for r in rects]
    if mask is not None and mask.any():
        rows, cols = np.nonzero(mask)
        xs += [float(cols.min()), float(cols.max())]
        ys += [float(rows.min()), float(rows.max())]
    if not xs:
        return 0, shape[0], 0, shape[1]
    reach = max((r.w for r in rects), default=0.0) / 2 + margin_px
    top, bottom = int(max(min(ys) - reach, 0)), int(min(max(ys) + reach, shape[0]))
    left, right = int(max(min(xs) - reach, 0)), int(min(max(xs) + reach, shape[1]))
    return top, bottom, left, right


def object_view(
    rgb: np.ndarray,
    rects: Sequence[GraspRect],
    jaw_size_px: float,
    colours: Sequence[tuple[int, int, int]] | None = None,
    mask: np.ndarray | None = None,
    numbered: bool = True,
    min_side_px: int = 480,
    centimetre_px: float | None = None,
    framed: Sequence[GraspRect] | None = None,
) -> np.ndarray:
    """The grasps drawn on the part of ``rgb`` around the object and the grasps, magnified by a whole factor
    (nearest-neighbour, so pixels stay visible) until its shorter side reaches ``min_side_px``; with
    ``centimetre_px`` (pixels of ``rgb`` per centimetre, e.g. at the table plane) a 1 cm scale bar in the
    bottom-left corner. ``framed`` (default: ``rects``) are the grasps the view must hold: the same ones for
    several views of one object give them the same part of the image at the same magnification."""
    top, bottom, left, right = crop_box(rgb.shape, rects if framed is None else framed, mask)
    crop = rgb[top:bottom, left:right]
    scale = max(1, int(np.ceil(min_side_px / max(min(crop.shape[:2]), 1))))
    magnified = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    moved = [GraspRect(x=(r.x - left) * scale, y=(r.y - top) * scale, theta=r.theta, w=r.w * scale) for r in rects]
    drawn = draw_grasps(magnified, moved, jaw_size_px * scale, colours, numbered)
    if centimetre_px is not None:
        _draw_scale_bar(drawn, round(centimetre_px * scale))
    return drawn


def _draw_scale_bar(canvas: np.ndarray, length_px: int) -> None:
    """A black bar of ``length_px`` labelled "1 cm" on a white patch in the bottom-left corner of ``canvas``."""
    x0, y0 = 8, canvas.shape[0] - 10
    cv2.rectangle(canvas, (x0 - 4, y0 - 16), (x0 + length_px + 34, y0 + 6), (255, 255, 255), cv2.FILLED)
    cv2.line(canvas, (x0, y0), (x0 + length_px, y0), (0, 0, 0), 3)
    cv2.putText(canvas, "1 cm", (x0 + length_px + 4, y0 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)


def depth_to_rgb(depth: np.ndarray) -> np.ndarray:
    """A viewable colour map of a depth image (near: bright, missing readings: as the farthest), scaled to the
    depths present."""
    finite = depth[np.isfinite(depth)]
    near, far = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    scaled = np.nan_to_num((far - depth) / max(far - near, 1e-9), nan=0.0)
    grey = np.clip(255 * scaled, 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
