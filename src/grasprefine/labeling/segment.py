"""Segmenting the object from the depth image: fit the table plane, keep what stands above it."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from grasprefine.labeling.config import LabelerConfig
from grasprefine.types import CameraModel

_PLANE_SAMPLES = 4000


@dataclass(frozen=True)
class Segmentation:
    """The object as seen in the depth image.

    Attributes:
        mask: (H, W) bool, the largest region standing above the table.
        height: (H, W) float, height of each pixel's surface above the fitted table plane, metres.
        plane: (a, b, c, d) of the table plane ``a X + b Y + c Z + d = 0`` in camera coordinates, unit normal
            pointing towards the camera.
    """

    mask: np.ndarray
    height: np.ndarray
    plane: np.ndarray


def camera_points(depth: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(H, W, 3) points in camera coordinates (X right, Y down, Z along the optical axis), metres."""
    rows, cols = np.indices(depth.shape, dtype=np.float64)
    z = depth.astype(np.float64)
    return np.stack([(cols + 0.5 - camera.cx) * z / camera.fx, (rows + 0.5 - camera.cy) * z / camera.fy, z], axis=-1)


def fit_table_plane(points: np.ndarray, config: LabelerConfig) -> np.ndarray:
    """RANSAC plane through the dominant flat surface (the table), refined by least squares on its inliers."""
    flat = points.reshape(-1, 3)
    rng = np.random.default_rng(0)
    # Sample pixels first (with replacement: RANSAC does not need distinct samples), then drop non-finite ones;
    # touching all 300 000 points here would cost more than the whole fit.
    sample = flat[rng.integers(0, len(flat), size=_PLANE_SAMPLES)]
    sample = sample[np.isfinite(sample).all(axis=1)]
    if len(sample) < 3:  # no usable depth at all: a plane above everything, so nothing counts as object
        return np.array([0.0, 0.0, -1.0, 0.0])
    best, best_count = None, -1
    for _ in range(config.plane_iterations):
        a, b, c = sample[rng.choice(len(sample), size=3, replace=False)]
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            continue
        normal /= norm
        count = int((np.abs((sample - a) @ normal) < config.plane_inlier_m).sum())
        if count > best_count:
            best, best_count = (normal, a), count
    if best is None:
        return np.array([0.0, 0.0, -1.0, float(np.median(sample[:, 2]))])
    normal, origin = best
    inliers = sample[np.abs((sample - origin) @ normal) < config.plane_inlier_m]
    centroid = inliers.mean(axis=0)
    normal = np.linalg.svd(inliers - centroid, full_matrices=False)[2][-1]
    if normal[2] > 0:  # point towards the camera (decreasing Z)
        normal = -normal
    return np.append(normal, -normal @ centroid)


def segment_object(depth: np.ndarray, camera: CameraModel, config: LabelerConfig) -> Segmentation:
    """Object mask from depth alone: pixels higher than ``min_object_height_m`` above the table plane, cleaned
    by a 3×3 opening, largest connected region only (one object per scene)."""
    points = camera_points(depth, camera)
    plane = fit_table_plane(points, config)
    height = points @ plane[:3] + plane[3]
    raw = (np.nan_to_num(height, nan=0.0) > config.min_object_height_m).astype(np.uint8)
    opened = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    mask = np.zeros(depth.shape, dtype=bool)
    if count > 1:
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        min_area = config.min_object_area_px * config.scale(depth.shape[1]) ** 2
        if stats[largest, cv2.CC_STAT_AREA] >= min_area:
            mask = labels == largest
    return Segmentation(mask, height, plane)
