"""Primitive shapes for tests with known answers: boxes and upright cylinders (metres)."""

from __future__ import annotations

import math

import numpy as np

CYLINDER_SEGMENTS = 64
"""Number of sides of the polygonal prism that stands in for a cylinder."""


def box_vertices(length: float, width: float, height: float) -> np.ndarray:
    """The 8 corners of a box centred on the origin with sides along x, y, z (metres)."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return corners * np.array([length, width, height]) / 2.0


def cylinder_vertices(radius: float, height: float, segments: int = CYLINDER_SEGMENTS) -> np.ndarray:
    """Vertices of an upright regular prism standing in for a cylinder; its corners lie on the circle (metres)."""
    angles = np.arange(segments) * 2.0 * math.pi / segments
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, -height / 2.0)])
    top = np.column_stack([ring, np.full(segments, height / 2.0)])
    return np.concatenate([bottom, top])
