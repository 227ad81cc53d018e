"""How a commanded gripper pose (x, y, z, yaw) becomes joint targets: directly, or through the UR5's IK.

The trial runner commands fingertip poses; a driver turns them into the targets of the scene's pose
servos. For the floating gripper these are its x, y, z and yaw joints themselves; for the UR5 they are the
six arm joints, from inverse kinematics (the solution nearest the previous one, so a path never flips
between elbow or wrist branches).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from grasprefine.robots.ur5 import Ur5Mount, flange_target, inverse_kinematics, top_down_grasp_pose

UR5_HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
"""The UR5's elbow-up home configuration, radians."""
IK_WAYPOINTS = 4
"""Cartesian waypoints solved by IK along a straight move; joint targets are interpolated between them."""


class PoseDriver(Protocol):
    """Joint targets for commanded fingertip poses."""

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray | None:
        """Targets for ``pose`` (x, y, z m; yaw rad), or None when it cannot be reached."""
        ...

    def path(self, start: np.ndarray, end: np.ndarray, steps: int, near: np.ndarray) -> np.ndarray | None:
        """(steps, n) targets moving from ``start`` to ``end`` in a straight line, or None if unreachable."""
        ...


class FloatingDriver:
    """The floating gripper's servos take the pose itself."""

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """The pose as targets."""
        return np.asarray(pose, dtype=float)

    def path(self, start: np.ndarray, end: np.ndarray, steps: int, near: np.ndarray) -> np.ndarray:
        """Linear interpolation, excluding ``start``."""
        fractions = np.arange(1, steps + 1)[:, None] / steps
        return start + (end - start) * fractions


class Ur5Driver:
    """The UR5's joint targets by inverse kinematics of the flange pose that puts the fingertips at the pose."""

    def __init__(self, mount: Ur5Mount) -> None:
        self.mount = mount

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray | None:
        """The IK solution nearest ``near`` (default: home), or None out of reach."""
        x, y, z, yaw = (float(v) for v in pose)
        solutions = inverse_kinematics(flange_target(top_down_grasp_pose(np.array([x, y, z]), yaw), self.mount))
        if not solutions:
            return None
        reference = UR5_HOME if near is None else near
        return min(solutions, key=lambda q: float(np.abs(np.angle(np.exp(1j * (q - reference)))).sum()))

    def path(self, start: np.ndarray, end: np.ndarray, steps: int, near: np.ndarray) -> np.ndarray | None:
        """IK at :data:`IK_WAYPOINTS` points of the straight move, each nearest the previous; joint-space
        interpolation between them (unwrapped, so no joint turns the long way round)."""
        knots = [np.asarray(near, dtype=float)]
        for fraction in np.linspace(0.0, 1.0, IK_WAYPOINTS + 1)[1:]:
            solution = self.joints(start + (end - start) * fraction, knots[-1])
            if solution is None:
                return None
            knots.append(knots[-1] + np.angle(np.exp(1j * (solution - knots[-1]))))
        knots_array = np.array(knots)
        times = np.linspace(0.0, 1.0, len(knots))
        fractions = np.arange(1, steps + 1) / steps
        return np.stack([np.interp(fractions, times, knots_array[:, j]) for j in range(knots_array.shape[1])], axis=1)
