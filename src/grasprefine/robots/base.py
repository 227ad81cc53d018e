"""What a robot that carries the gripper provides: its MuJoCo model and a driver for its pose servos."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from grasprefine._mujoco import mujoco
    from grasprefine.sim.config import SimConfig


APPROACH, GRASP_OR_LIFT, CARRY = "approach pose", "grasp or lift pose", "carry from"
"""The parts of a trial's motion a robot may fail to reach (:meth:`PoseDriver.plan`)."""


@dataclass(frozen=True)
class TrialMotion:
    """A trial's targets for a robot's n pose servos.

    Attributes:
        start: (n,) at the approach pose, where the trial starts.
        descent: (steps, n), one row per physics step, straight down to the grasp pose (the start left out).
        lift: (steps, n), straight up from the grasp pose to the lifted one.
        carry: (steps, n) through the carry's poses (transport and shake), one per step; no rows without them.
    """

    start: np.ndarray
    descent: np.ndarray
    lift: np.ndarray
    carry: np.ndarray


def straight_line(start: np.ndarray, end: np.ndarray, steps: int) -> np.ndarray:
    """(steps, len(start)) points from ``start`` to ``end`` at equal spacing, ``start`` left out."""
    fractions = np.arange(1, steps + 1)[:, None] / steps
    return start + (end - start) * fractions


class PoseDriver(Protocol):
    """Joint targets of a robot's pose servos for commanded fingertip poses (x, y, z metres; yaw radians)."""

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray | None:
        """Targets for ``pose``, nearest ``near`` where there is a choice, or None when it cannot be reached."""
        ...

    def plan(
        self, approach: np.ndarray, at_grasp: np.ndarray, lifted: np.ndarray, steps: tuple[int, int], carry: np.ndarray
    ) -> TrialMotion | str:
        """A trial's motion: from ``approach`` down to ``at_grasp`` in ``steps[0]`` physics steps, up to ``lifted``
        in ``steps[1]``, then through the ``carry`` poses (k, 4; one per step); or which part it cannot reach
        (:data:`APPROACH`, :data:`GRASP_OR_LIFT`, :data:`CARRY`)."""
        ...


class Robot(Protocol):
    """A robot that carries the RG2-like hand.

    Attributes:
        name: its name in :data:`grasprefine.robots.ROBOTS` and ``SimConfig.robot``.
        pose_joints: names of the MuJoCo joints that place the hand, in the order of their servos (the
            scene's first actuators).
    """

    name: str
    pose_joints: tuple[str, ...]

    def add_to_scene(self, spec: mujoco.MjSpec, config: SimConfig) -> None:
        """Add the robot with the hand (body ``gripper``), its pose servos, then the opening servo, to ``spec``;
        every body of the robot hangs below one child of the world body (its contacts with the object are
        touches)."""
        ...

    def driver(self, config: SimConfig) -> PoseDriver:
        """The driver of the robot's pose servos."""
        ...
