"""Keypoints on the shape's skeleton (medial axis), each with the radius of its inscribed circle.

The skeleton is scikit-image's thinning of the shape (one pixel wide, on the medial axis up to a pixel) and
the inscribed radius at a skeleton pixel is its Euclidean distance to the background (SciPy's exact
distance transform; OpenCV's multi-threaded one differs in its last bits with the thread count, which made
keypoint order, and so candidates, vary between runs). ``skimage.morphology.medial_axis`` gives the same axis
but costs ≈ 30 ms per image in building its lookup table; thinning plus the distance transform costs a few ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import convolve, distance_transform_edt
from skimage.morphology import skeletonize

from grasprefine.labeling.config import LabelerConfig

_PAD = 2


@dataclass(frozen=True)
class Keypoints:
    """Skeleton keypoints.

    Attributes:
        centres: (k, 2) keypoint positions (column, row), pixel-centre convention.
        radii: (k,) inscribed-circle radius at each keypoint, pixels.
        kinds: (k,) ``junction``, ``end`` or ``branch`` (a sample along a branch).
        skeleton: (H, W) bool skeleton of the shape.
    """

    centres: np.ndarray
    radii: np.ndarray
    kinds: np.ndarray
    skeleton: np.ndarray


def find_keypoints(shape: np.ndarray, config: LabelerConfig) -> Keypoints:
    """Skeleton keypoints of ``shape``: junctions and ends first, then samples every ≈ spacing along branches.

    Skeleton points whose inscribed radius is under ``min_keypoint_radius_px`` (spurs into corners and noise)
    are ignored. Sampling is greedy: a point is kept if no kept keypoint lies within the spacing. Keypoints
    whose circle lies inside a larger keypoint's circle are dropped (spurs near a wide centre).
    """
    scale = config.scale(shape.shape[1])
    skeleton = np.zeros(shape.shape, dtype=bool)
    radius = np.zeros(shape.shape)
    rows, cols = np.nonzero(shape)
    if rows.size == 0:
        return Keypoints(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype="<U8"), skeleton)
    top, left = max(rows.min() - _PAD, 0), max(cols.min() - _PAD, 0)
    bottom, right = rows.max() + _PAD + 1, cols.max() + _PAD + 1
    crop = shape[top:bottom, left:right]
    skeleton[top:bottom, left:right] = skeletonize(crop)
    radius[top:bottom, left:right] = distance_transform_edt(crop)
    skeleton &= radius >= config.min_keypoint_radius_px * scale

    ring = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]])
    neighbours = convolve(skeleton[top:bottom, left:right].astype(np.int32), ring, mode="constant")
    rows, cols = np.nonzero(skeleton)
    count = neighbours[rows - top, cols - left]
    kinds = np.where(count >= 3, 0, np.where(count <= 1, 1, 2))  # 0 junction, 1 end, 2 branch
    # Junctions, then ends, then branch points from the widest: the centre of a shape comes before its spurs.
    order = np.lexsort((cols, rows, -radius[rows, cols], kinds))
    spacing = config.keypoint_spacing_px * scale
    special_spacing = 3.0 * scale
    chosen: list[int] = []
    for index in order:
        point = np.array([cols[index], rows[index]], dtype=float)
        if kinds[index] < 2:
            others, limit = chosen, special_spacing
        else:
            # Branch samples keep their spacing from junctions and each other, not from the ends: on a short
            # branch the widest point between two ends is still a keypoint.
            others, limit = [i for i in chosen if kinds[i] != 1], spacing
        if others:
            kept = np.stack([cols[others], rows[others]], axis=1)
            if np.min(np.hypot(*(kept - point).T)) < limit:
                continue
        chosen.append(int(index))
    chosen = _drop_contained(chosen, cols, rows, radius[rows, cols], tolerance=scale)
    chosen_rows, chosen_cols = rows[chosen], cols[chosen]
    centres = np.stack([chosen_cols + 0.5, chosen_rows + 0.5], axis=1).astype(float)
    names = np.array(["junction", "end", "branch"])[kinds[chosen]]
    return Keypoints(centres, radius[chosen_rows, chosen_cols], names, skeleton)


def _drop_contained(
    chosen: list[int], cols: np.ndarray, rows: np.ndarray, radii: np.ndarray, tolerance: float
) -> list[int]:
    """Drop keypoints whose inscribed circle lies inside a larger keypoint's circle (within ``tolerance`` px):
    they sit on spurs of the skeleton and would only propose off-centre copies of the larger one's grasps."""
    kept: list[int] = []
    for index in sorted(chosen, key=lambda i: (-radii[i], rows[i], cols[i])):
        inside = any(
            math.hypot(cols[index] - cols[k], rows[index] - rows[k]) + radii[index] <= radii[k] + tolerance
            for k in kept
        )
        if not inside:
            kept.append(index)
    return sorted(kept, key=chosen.index)
