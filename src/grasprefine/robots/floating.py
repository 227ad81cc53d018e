"""The floating gripper: the hand on x, y, z slides and a yaw hinge, each with a position servo.

Its servos take the commanded fingertip pose itself. Fast, and the model of the PyBullet engine too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from grasprefine.grippers import get_gripper
from grasprefine.grippers.base import position_actuator
from grasprefine.robots.base import TrialMotion, straight_line

if TYPE_CHECKING:
    from grasprefine._mujoco import mujoco
    from grasprefine.sim.config import SimConfig

YAW_FORCE_LIMIT = 20.0
"""Largest torque of the yaw servo, N·m."""
YAW_INERTIA = 0.012
"""Rotational inertia the yaw servo is critically damped for, kg·m²."""


class FloatingDriver:
    """The floating gripper's servos take the pose itself."""

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """The pose as targets."""
        return np.asarray(pose, dtype=float)

    def plan(
        self, approach: np.ndarray, at_grasp: np.ndarray, lifted: np.ndarray, steps: tuple[int, int], carry: np.ndarray
    ) -> TrialMotion:
        """The poses as targets, the descent and lift interpolated linearly (see :meth:`PoseDriver.plan`)."""
        return TrialMotion(
            np.asarray(approach, dtype=float),
            straight_line(approach, at_grasp, steps[0]),
            straight_line(at_grasp, lifted, steps[1]),
            np.asarray(carry, dtype=float).reshape(-1, 4),
        )


class FloatingRobot:
    """The hand on x/y/z slides and a yaw hinge, gravity-compensated, with critically damped servos."""

    name = "floating"
    pose_joints = ("gripper_x", "gripper_y", "gripper_z", "gripper_yaw")

    def add_to_scene(self, spec: mujoco.MjSpec, config: SimConfig) -> None:
        """The hand's body on its four joints, their servos, the opening servo."""
        from grasprefine._mujoco import mujoco  # MuJoCo loads only when a MuJoCo scene is built

        hand = get_gripper(config.gripper)

        palm = spec.worldbody.add_body(name="gripper", pos=[0, 0, 0], gravcomp=1.0)
        for axis_name, axis in (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("z", [0, 0, 1])):
            palm.add_joint(name=f"gripper_{axis_name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        palm.add_joint(name="gripper_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=0.01)
        hand.add_hand(spec, palm, config)
        g = config.gripper
        moving_mass = g.palm_mass + 2 * g.finger_mass
        kv = 2.0 * np.sqrt(g.position_gain * moving_mass)  # critically damped
        joint = mujoco.mjtTrn.mjTRN_JOINT
        for axis in "xyz":
            position_actuator(spec, f"servo_{axis}", joint, f"gripper_{axis}", g.position_gain, kv, g.palm_force_limit)
        yaw_kv = 2.0 * np.sqrt(g.yaw_gain * YAW_INERTIA)
        position_actuator(spec, "servo_yaw", joint, "gripper_yaw", g.yaw_gain, yaw_kv, YAW_FORCE_LIMIT)
        hand.add_opening_actuator(spec, config)

    def driver(self, config: SimConfig) -> FloatingDriver:
        """The pose itself as targets."""
        return FloatingDriver()


FLOATING = FloatingRobot()
"""The floating gripper."""
