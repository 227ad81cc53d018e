"""Judging grasps on the capture itself with the learned grasp-quality network: no simulation, well under a second.

The labeller's candidates on the capture seed a search: around each, ``proposals`` Gaussian perturbations of its
rectangle; the network predicts every proposal's success from its grasp-aligned crop of the capture (the crop the
network was trained on: heights above the table, metres, at the table plane's scale), and the best-predicted
grasps that are apart from each other are kept. A grasp's pose follows from the capture alone: its centre
``grasp_depth`` below the surface seen under it (never closer than ``table_clearance`` to the table plane), its
closing axis the rectangle's direction in the table plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from grasprefine.labeling.candidate import Candidate
from grasprefine.labeling.capture import Capture, surface_point
from grasprefine.learning.crop import grasp_crops
from grasprefine.learning.model import SavedModel
from grasprefine.sim.config import TrialConfig
from grasprefine.types import CameraModel, GraspRect


@dataclass(frozen=True)
class NetworkSearchConfig:
    """The network's search around the labeller's candidates.

    Attributes:
        proposals: perturbed rectangles scored around each candidate (the candidate itself besides).
        std: standard deviation of the perturbation of x, y (pixels), θ (degrees) and w (pixels).
        min_separation_px: kept grasps' centres are at least this far apart unless their angles differ by more
            than ``min_separation_deg``.
        min_separation_deg: see ``min_separation_px``.
    """

    proposals: int = 64
    std: tuple[float, float, float, float] = (4.0, 4.0, 10.0, 4.0)
    min_separation_px: float = 6.0
    min_separation_deg: float = 30.0


def overhead_camera(capture: Capture, plane: np.ndarray) -> CameraModel:
    """The capture's camera with its height set to the table plane's distance along the optical axis, as the
    network's crops take it (``plane``: ``a X + b Y + c Z + d = 0`` in camera coordinates)."""
    distance = float(-plane[3] / plane[2])
    x, y, _ = capture.camera.position
    return replace(capture.camera, position=(x, y, distance))


def network_search(
    capture: Capture,
    plane: np.ndarray,
    candidates: list[Candidate],
    model: SavedModel,
    top: int,
    config: NetworkSearchConfig,
    rng: np.random.Generator,
) -> list[tuple[GraspRect, float, int]]:
    """The ``top`` best-predicted distinct grasps around ``candidates``: (rectangle, predicted success, index of
    the candidate it grew from), best first."""
    camera = overhead_camera(capture, plane)
    rects: list[GraspRect] = []
    origins: list[int] = []
    for index, candidate in enumerate(candidates):
        start = np.array(candidate.rect.as_tuple())
        moved = start + np.asarray(config.std) * rng.standard_normal((config.proposals, 4))
        moved[:, 3] = np.maximum(moved[:, 3], 1.0)
        rects += [candidate.rect] + [GraspRect(*row) for row in moved]
        origins += [index] * (config.proposals + 1)
    crops = grasp_crops(capture.depth_m, rects, camera, model.net.crop)
    openings = np.array([r.w * camera.position[2] / camera.fx for r in rects])
    probability, score = model.net.predict(crops, openings)
    order = np.lexsort((-score, -probability))
    kept: list[tuple[GraspRect, float, int]] = []
    for i in order:
        rect = rects[i]
        if all(_apart(rect, other, config) for other, _, _ in kept):
            kept.append((rect, float(probability[i]), origins[i]))
        if len(kept) == top:
            break
    return kept


def _apart(a: GraspRect, b: GraspRect, config: NetworkSearchConfig) -> bool:
    turned = abs((a.theta - b.theta + 90.0) % 180.0 - 90.0)
    return math.hypot(a.x - b.x, a.y - b.y) >= config.min_separation_px or turned > config.min_separation_deg


def rect_pose(rect: GraspRect, capture: Capture, plane: np.ndarray, trial: TrialConfig) -> tuple:
    """A capture rectangle's grasp in the camera frame: (centre, approach, closing axis, opening), metres.

    The centre is ``trial.grasp_depth`` below the surface seen around the rectangle's centre (the median reading
    within 5 pixels) along the table's normal, and at least ``trial.table_clearance`` above the table; the
    approach is against the normal; the closing axis is the rectangle's direction projected onto the table; the
    opening is ``w`` at the surface's depth.
    """
    normal, offset = plane[:3], plane[3]
    surface = surface_point(capture, rect.x, rect.y)
    height = float(normal @ surface + offset)
    down = min(trial.grasp_depth, max(height - trial.table_clearance, 0.0))
    centre = surface - down * normal
    theta = math.radians(rect.theta)
    direction = np.array([math.cos(theta), -math.sin(theta), 0.0])  # counter-clockwise on screen
    axis = direction - (direction @ normal) * normal
    opening = rect.w * float(surface[2]) / capture.camera.fx
    return centre, -normal, axis / np.linalg.norm(axis), opening
