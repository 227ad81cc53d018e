"""Core value types shared by every layer of grasprefine.

Conventions (see ``docs/conventions.md``):

* World frame: metres, z up, table top at z = 0; the overhead camera looks straight down.
* Image: ``x`` is the column (pixels, to the right), ``y`` is the row (pixels, downwards); the origin is the
  top-left corner of the top-left pixel, so the centre of pixel (col i, row j) is at (i + 0.5, j + 0.5).
* A grasp rectangle ``(x, y, theta, w)``: centre pixel (x, y); ``theta`` in degrees is the direction of the
  jaws' closing axis in the image, counter-clockwise *as seen on screen* from the +x (column) axis, wrapped
  to [-90, 90); ``w`` is the jaw opening in pixels along that axis.

This module imports nothing from the rest of the package.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np


class GraspRefineError(Exception):
    """Base class of every error grasprefine raises on purpose."""


class ObjectError(GraspRefineError):
    """An object specification or mesh cannot be used; the message names the object and the problem."""

    def __init__(self, spec: str, problem: str) -> None:
        super().__init__(f"object {spec!r}: {problem}")
        self.spec = spec
        self.problem = problem


class SimulationError(GraspRefineError):
    """The simulator could not bring a scene into a usable state (e.g. the object never settles)."""


def wrap_angle_deg(theta_deg: float) -> float:
    """Wrap an axis direction in degrees to [-90, 90) (a closing axis is symmetric under 180°)."""
    return (theta_deg + 90.0) % 180.0 - 90.0


@dataclass(frozen=True)
class GraspRect:
    """A parallel-jaw grasp drawn on the overhead image.

    Attributes:
        x: centre column in pixels (to the right).
        y: centre row in pixels (downwards).
        theta: closing-axis direction in degrees, counter-clockwise on screen from +x; wrapped to [-90, 90).
        w: jaw opening in pixels along the closing axis (> 0).
    """

    x: float
    y: float
    theta: float
    w: float

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.theta, self.w)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"a grasp rectangle's x, y, theta and w must be finite, got {values}")
        if self.w <= 0:
            raise ValueError(f"a grasp rectangle's opening w must be > 0 pixels, got {self.w:g}")
        object.__setattr__(self, "theta", wrap_angle_deg(float(self.theta)))

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(x, y, theta, w)`` as plain floats."""
        return (float(self.x), float(self.y), float(self.theta), float(self.w))

    def axis(self) -> np.ndarray:
        """Unit vector of the closing axis in image coordinates (column, row)."""
        t = math.radians(self.theta)
        return np.array([math.cos(t), -math.sin(t)])


@dataclass(frozen=True)
class CameraModel:
    """Pinhole model of the overhead camera, looking straight down (-z) from ``position``.

    The image column axis is world +x and the row axis is world -y. Depth is the distance along the optical
    axis, in metres.

    Attributes:
        width: image width in pixels.
        height: image height in pixels.
        fx: focal length along columns, in pixels.
        fy: focal length along rows, in pixels.
        cx: principal point column in pixels (image-corner origin).
        cy: principal point row in pixels (image-corner origin).
        position: camera centre in the world frame, metres.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: tuple[float, float, float]

    @staticmethod
    def from_fovy(width: int, height: int, fovy_deg: float, position: tuple[float, float, float]) -> CameraModel:
        """Square-pixel camera with vertical field of view ``fovy_deg`` (MuJoCo's convention)."""
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return CameraModel(width, height, f, f, width / 2.0, height / 2.0, tuple(float(p) for p in position))

    def intrinsics_matrix(self) -> np.ndarray:
        """The 3×3 intrinsics matrix K (pixels)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description, including K and the axis conventions."""
        data = asdict(self)
        data["K"] = self.intrinsics_matrix().tolist()
        data["looks_along"] = [0.0, 0.0, -1.0]
        data["image_x_axis_world"] = [1.0, 0.0, 0.0]
        data["image_y_axis_world"] = [0.0, -1.0, 0.0]
        data["depth"] = "metres along the optical axis"
        return data


@dataclass(frozen=True)
class WorldGrasp:
    """A top-down grasp in the world frame, ready to execute.

    Attributes:
        position: fingertip centre at the grasp, metres (x, y on the closing axis centre; z = the
            height of the fingertips' lower edge when closing).
        yaw: closing-axis direction about world +z, radians.
        opening: jaw opening before closing, metres (already clipped to the gripper's maximum).
        approach_height: fingertip height from which the descent starts, metres.
        clipped: True when the requested opening exceeded the gripper's maximum and was clipped.
        requested_opening: the opening the rectangle asked for, metres.
        surface_height: the object's top under the jaws, metres (0 when the jaws are over the table).
    """

    position: tuple[float, float, float]
    yaw: float
    opening: float
    approach_height: float
    clipped: bool
    requested_opening: float
    surface_height: float


class Outcome(StrEnum):
    """The four outcomes of one grasp trial (paper §III-A)."""

    NO_LIFT = "no_lift"
    """Object pushed or untouched, never lifted off the table."""
    DROPPED = "dropped"
    """Object lifted off the table, then lost before the end of the hold."""
    LIFTED_ROTATED = "lifted_rotated"
    """Object held at the end, rotated more than the stable threshold."""
    LIFTED_STABLE = "lifted_stable"
    """Object held at the end with negligible rotation."""


@dataclass(frozen=True)
class TrialResult:
    """The result of one simulated grasp trial.

    Attributes:
        success: object lifted above the success height, held between both pads, fingers not closed on nothing.
        outcome: one of :class:`Outcome`.
        rotation_deg: geodesic angle between the object's orientation before the grasp and at the trial's end,
            degrees.
        score: paper eq. 1: ``1 - |Δθ|/π`` on success, ``-1 + |Δθ|/π`` on failure; exactly -1 when the gripper
            never touched the object.
        lift_m: rise of the object's centre of mass at the end of the hold, metres.
        max_lift_m: largest rise of the centre of mass during lift and hold, metres.
        final_opening_m: jaw opening at the end, metres.
        touched: whether the gripper touched the object at any moment of the trial.
        sim_error: why the physics is not trustworthy (NaN, object shot away), or None; never a success.
        seed: the seed this trial's perturbation was drawn from.
        perturbation: the perturbation applied (offsets in metres and degrees, friction factor).
        lost_in: for a failure without a simulation error, the phase of the trial in which the object was lost
            (``lift``, ``hold``, ``transport`` or ``shake``: the first at whose end the gripper did not hold it
            up; ``lift`` also when it never rose); None for a success or a simulation error.
    """

    success: bool
    outcome: Outcome
    rotation_deg: float
    score: float
    lift_m: float
    max_lift_m: float
    final_opening_m: float
    touched: bool
    sim_error: str | None = None
    seed: int = 0
    perturbation: dict[str, float] = field(default_factory=dict)
    lost_in: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        data = asdict(self)
        data["outcome"] = str(self.outcome)
        return data


@dataclass(frozen=True)
class GraspResult:
    """``N`` trials of one grasp: it succeeds only if every trial succeeds; its reward is the mean score.

    Attributes:
        rect: the grasp as drawn on the image.
        world: the world grasp it maps to.
        trials: one result per trial, in trial order.
    """

    rect: GraspRect
    world: WorldGrasp
    trials: tuple[TrialResult, ...]

    @property
    def success(self) -> bool:
        """True when every trial succeeded."""
        return bool(self.trials) and all(t.success for t in self.trials)

    @property
    def score(self) -> float:
        """Mean score over the trials (the refinement reward)."""
        return float(np.mean([t.score for t in self.trials])) if self.trials else -1.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "rect": list(self.rect.as_tuple()),
            "success": self.success,
            "score": self.score,
            "opening_m": self.world.opening,
            "opening_clipped": self.world.clipped,
            "requested_opening_m": self.world.requested_opening,
            "grasp_position_m": list(self.world.position),
            "grasp_yaw_deg": math.degrees(self.world.yaw),
            "trials": [t.to_dict() for t in self.trials],
        }


@dataclass(frozen=True)
class SearchCounts:
    """What a refinement search spent, as its session counted it (a refiner's result and a run's row alike).

    Attributes:
        trials_used: simulated trials spent by the search (the budget's unit; cache hits are free).
        trials_to_first_success: trials spent when a grasp first succeeded (None: never).
        evaluations: grasp evaluations requested, cache hits included.
        cache_hits: evaluations answered by the cache.
        wall_s: wall time of the search, seconds.
    """

    trials_used: int
    trials_to_first_success: int | None
    evaluations: int
    cache_hits: int
    wall_s: float

    @classmethod
    def values_of(cls, source: object) -> dict[str, object]:
        """These fields' values on ``source`` (a session, a result), by name: to build a result or a row."""
        return {f.name: getattr(source, f.name) for f in dataclasses.fields(cls)}
