"""Judging grasps on the capture itself with the learned grasp-quality network: no simulation, well under a second.

The labeller's candidates on the capture seed a search: around each, ``proposals`` Gaussian perturbations of its
rectangle; the network predicts every proposal's success from its grasp-aligned crop of the capture (the crop the
network was trained on: heights above the table, metres, at the table plane's scale), and the best-predicted
grasps that are apart from each other are kept. A grasp's pose follows from the capture alone, as the simulated
worlds map an image rectangle to a grasp (:func:`rect_pose`). The crops take heights as the camera's distance to
the table minus the depth: the capture must look straight down at the table (:func:`check_overhead`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from grasprefine.labeling.candidate import Candidate
from grasprefine.labeling.capture import Capture, CaptureError
from grasprefine.labeling.segment import Segmentation
from grasprefine.learning.crop import grasp_crops, opening_m
from grasprefine.sim.config import GripperConfig, TrialConfig
from grasprefine.sim.mapping import surface_depth
from grasprefine.types import CameraModel, GraspRect

if TYPE_CHECKING:
    from grasprefine.learning.model import SavedModel  # PyTorch: loaded only when a model is used


@dataclass(frozen=True)
class NetworkSearchConfig:
    """The network's search around the labeller's candidates.

    Attributes:
        proposals: perturbed rectangles scored around each candidate (the candidate itself besides).
        std: standard deviation of the perturbation of x, y (pixels), θ (degrees) and w (pixels).
        min_separation_px: kept grasps' centres are at least this far apart unless their angles differ by more
            than ``min_separation_deg``.
        min_separation_deg: see ``min_separation_px``.
        verified: the best proposals ``both`` judges on the reconstruction, in the network's order.
    """

    proposals: int = 64
    std: tuple[float, float, float, float] = (4.0, 4.0, 10.0, 4.0)
    min_separation_px: float = 6.0
    min_separation_deg: float = 30.0
    verified: int = 8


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
    openings = np.array([opening_m(r, camera) for r in rects])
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


MAX_TILT_DEG = 10.0
"""Largest angle between the optical axis and the table's normal the network's crops allow, degrees: they take
heights as the camera's distance to the table minus the depth, which holds for a camera looking straight down."""


class NotOverheadError(CaptureError):
    """The capture does not look straight down at the table, as the network's crops need."""


def check_overhead(capture: Capture, plane: np.ndarray) -> None:
    """Raise unless the capture looks (within :data:`MAX_TILT_DEG`) straight down at the table plane.

    Raises:
        NotOverheadError: the camera is tilted further.
    """
    tilt = math.degrees(math.acos(min(1.0, abs(float(plane[2]) / float(np.linalg.norm(plane[:3]))))))
    if tilt > MAX_TILT_DEG:
        raise NotOverheadError(
            capture.source or Path("capture"),
            f"the camera looks {tilt:.0f}° away from straight down at the table; the network method needs at most "
            f"{MAX_TILT_DEG:.0f}° (use the reconstruct method)",
        )


def rect_pose(
    rect: GraspRect, capture: Capture, segmentation: Segmentation, trial: TrialConfig, gripper: GripperConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """A capture rectangle's grasp in the camera frame as the image→world mapping of the simulated worlds makes
    it (:func:`~grasprefine.sim.mapping.image_to_world`): (fingertips' centre, approach, closing axis, opening,
    the surface's height above the fingertips), metres.

    The surface is the object's highest point under the jaws' footprint (``w`` × the pad width), seen along the
    rectangle's centre ray; the fingertips go ``trial.grasp_depth`` below it along the table's normal, never
    closer than ``trial.table_clearance`` to the table; the approach is against the normal; the closing axis is
    the rectangle's direction in the table plane; the opening is ``w`` at the surface's depth, clipped to the
    gripper's.
    """
    camera = overhead_camera(capture, segmentation.plane)
    depth = surface_depth(rect, camera, segmentation.depth, segmentation.mask, gripper.pad_size[1])
    ray = np.array([(rect.x - camera.cx) / camera.fx, (rect.y - camera.cy) / camera.fy, 1.0])
    normal, offset = segmentation.plane[:3], segmentation.plane[3]
    surface = depth * ray
    height = float(normal @ surface + offset)
    tip = max(height - trial.grasp_depth, trial.table_clearance)
    centre = surface - (height - tip) * normal
    theta = math.radians(rect.theta)
    direction = np.array([math.cos(theta), -math.sin(theta), 0.0])  # counter-clockwise on screen
    axis = direction - (direction @ normal) * normal
    opening = min(rect.w * depth / camera.fx, gripper.max_opening)
    return centre, -normal, axis / np.linalg.norm(axis), opening, height - tip
