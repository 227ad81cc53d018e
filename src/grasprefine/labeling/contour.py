"""The object's boundary: outer contour and holes, simplified, sampled with outward normals.

Coordinates follow the image convention of :mod:`grasprefine.types` (pixel centres at half-integers).
OpenCV traces the centres of boundary pixels, half a pixel inside the true edge; samples are moved out by
half a pixel along their normal so that contact distances measure the silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from grasprefine.labeling.config import LabelerConfig


@dataclass(frozen=True)
class Boundary:
    """The simplified boundary of a mask.

    Attributes:
        polygons: simplified polygons, (n, 2) float (column, row); the first is the outer contour.
        is_hole: for each polygon, whether it bounds a hole.
        shape: (H, W) bool raster of the simplified shape (outer polygon minus holes).
        points: (m, 2) contour samples (column, row), on edges long enough to be straight.
        normals: (m, 2) unit normals at the samples, pointing out of the material.
    """

    polygons: list[np.ndarray]
    is_hole: list[bool]
    shape: np.ndarray
    points: np.ndarray
    normals: np.ndarray


def trace_boundary(mask: np.ndarray, config: LabelerConfig) -> Boundary | None:
    """Outer contour of the largest region and its holes, simplified with ``approxPolyDP``; None if empty."""
    scale = config.scale(mask.shape[1])
    contours, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    outer_index = max(
        (i for i in range(len(contours)) if hierarchy[0][i][3] < 0), key=lambda i: cv2.contourArea(contours[i])
    )
    chosen = [outer_index] + [
        i
        for i in range(len(contours))
        if hierarchy[0][i][3] == outer_index and cv2.contourArea(contours[i]) >= config.min_hole_area_px * scale**2
    ]
    polygons, holes = [], []
    for i in chosen:
        epsilon = config.simplify_fraction * cv2.arcLength(contours[i], True)
        simplified = cv2.approxPolyDP(contours[i], epsilon, True).reshape(-1, 2).astype(np.float64) + 0.5
        if len(simplified) >= 3:
            polygons.append(simplified)
            holes.append(i != outer_index)
    if not polygons or holes[0]:
        return None
    shape = _rasterize(polygons, holes, mask.shape)
    points, normals = _sample_edges(polygons, holes, config.min_straight_edge_px * scale, config.contact_step_px)
    return Boundary(polygons, holes, shape, points, normals)


def _rasterize(polygons: list[np.ndarray], holes: list[bool], shape: tuple[int, int]) -> np.ndarray:
    canvas = np.zeros(shape, dtype=np.uint8)
    for polygon, hole in zip(polygons, holes, strict=True):
        cv2.fillPoly(canvas, [np.round((polygon - 0.5) * 16).astype(np.int32)], 0 if hole else 1, shift=4)
    return canvas.astype(bool)


def _signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _sample_edges(
    polygons: list[np.ndarray], holes: list[bool], min_edge: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Samples every ``step`` pixels along edges at least ``min_edge`` long, with outward material normals."""
    points, normals = [], []
    for polygon, hole in zip(polygons, holes, strict=True):
        starts, ends = polygon, np.roll(polygon, -1, axis=0)
        # With rows growing downwards, a positive shoelace area means clockwise on screen; the right-hand
        # normal (dy, -dx) then points out of the polygon. Material lies inside outer contours, outside holes.
        orientation = 1.0 if _signed_area(polygon) > 0 else -1.0
        side = -orientation if hole else orientation
        for start, end in zip(starts, ends, strict=True):
            edge = end - start
            length = float(np.hypot(*edge))
            if length < min_edge:
                continue
            direction = edge / length
            normal = side * np.array([direction[1], -direction[0]])
            # Keep clear of the corners: a contact on a corner is not on a straight stretch.
            margin = min(2.0, length / 4)
            offsets = np.arange(margin, length - margin + 1e-9, step)
            samples = start + offsets[:, None] * direction + 0.5 * normal
            points.append(samples)
            normals.append(np.repeat(normal[None], len(samples), axis=0))
    if not points:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(points), np.concatenate(normals)
