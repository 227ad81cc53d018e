"""The UR5 arm carrying the gripper: kinematics, mounting, home pose, IK choice, driver and MuJoCo model.

Kinematics from the UR5's published standard Denavit–Hartenberg parameters: forward kinematics gives the
flange pose in the arm's base frame; inverse kinematics is the closed form for UR arms (Hawkins 2013,
"Analytic inverse kinematics for the Universal Robots UR-5/UR-10"), up to eight solutions, of which
:func:`nearest_solution` picks the one nearest a reference (the home pose by default). Lengths in metres,
angles in radians.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from grasprefine.grippers import get_gripper
from grasprefine.grippers.base import ARM_LINKS, GRIPPER_GROUP, position_actuator
from grasprefine.robots.base import APPROACH, CARRY, GRASP_OR_LIFT, TrialMotion, straight_line

if TYPE_CHECKING:
    from grasprefine._mujoco import mujoco
    from grasprefine.sim.config import ArmMount, SimConfig

D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
"""d_i, metres."""
A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
"""a_i, metres."""
ALPHA = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])
"""α_i, radians."""
JOINT_LIMITS = np.array([[-2 * math.pi, 2 * math.pi]] * 6)
"""UR5 joint limits (±360° on every joint), radians."""
HOME_JOINTS = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
"""The UR5's usual elbow-up home configuration, radians: IK solutions nearest it are preferred."""

MASSES = (3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)
"""Link masses, kilograms (from the UR5's published description)."""
RADII = (0.06, 0.055, 0.045, 0.04, 0.04, 0.035)
"""Capsule radii of the simplified links in the MuJoCo model, metres."""
TORQUE_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
"""Joint torque limits, N·m (UR5 data sheet: 150 N·m for the three large joints, 28 for the wrists)."""
SERVO_GAIN = 2000.0
"""Stiffness of the joint servos, N·m/rad."""
JOINT_INERTIA = (1.0, 1.5, 0.4, 0.1, 0.1, 0.1)
"""Rough inertia seen by each joint, kg·m², for critically damped servos."""
IK_WAYPOINTS = 4
"""Cartesian waypoints solved by IK along a straight move; joint targets are interpolated between them."""
FOLLOW_KNOT_STEPS = 10
"""Along the carry (:meth:`Ur5Driver.plan`), every this many steps a pose is solved by IK (20 ms at the 2 ms
step: ten knots per cycle of a 5 Hz shake); joint targets are interpolated between them."""


def dh_transforms(thetas: np.ndarray, links: int | np.ndarray) -> np.ndarray:
    """Standard DH transforms ``Rz(θ) Tz(d) Tx(a) Rx(α)`` of joint angles ``thetas`` (any shape) of ``links``
    (a link index, or indices broadcasting against ``thetas``): shape ``thetas.shape + (4, 4)``."""
    thetas = np.asarray(thetas, dtype=float)
    ct, st = np.cos(thetas), np.sin(thetas)
    ca, sa, a, d = np.cos(ALPHA[links]), np.sin(ALPHA[links]), A[links], D[links]
    out = np.zeros((*thetas.shape, 4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2], out[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    out[..., 2, 1], out[..., 2, 2], out[..., 2, 3] = sa, ca, d
    out[..., 3, 3] = 1.0
    return out


def forward_kinematics(joints: np.ndarray) -> np.ndarray:
    """The flange pose (4×4) in the base frame for six joint angles; for an (n, 6) array, the n poses (n, 4, 4)."""
    joints = np.asarray(joints, dtype=float)
    links = dh_transforms(np.atleast_2d(joints), np.arange(6))
    pose = links[:, 0]
    for link in range(1, 6):
        pose = pose @ links[:, link]
    return pose if joints.ndim == 2 else pose[0]


def _rigid_inverse(transforms: np.ndarray) -> np.ndarray:
    """The inverses of rigid transforms (..., 4, 4): rotation transposed, translation rotated back."""
    inverse = np.zeros_like(transforms)
    rotation_t = np.swapaxes(transforms[..., :3, :3], -1, -2)
    inverse[..., :3, :3] = rotation_t
    inverse[..., :3, 3] = -(rotation_t @ transforms[..., :3, 3, None])[..., 0]
    inverse[..., 3, 3] = 1.0
    return inverse


def _wrap(angles: np.ndarray) -> np.ndarray:
    return (angles + math.pi) % (2 * math.pi) - math.pi


def _clipped(values: np.ndarray) -> np.ndarray:
    return np.clip(values, -1.0, 1.0)


def solve_branches(targets: np.ndarray, tolerance: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """The eight closed-form branches (shoulder left/right × wrist up/down × elbow up/down) of every flange pose
    of ``targets`` (k, 4, 4), base frame, solved together as arrays: joints (k, 8, 6), each in [−π, π), and
    which of them are solutions (k, 8).

    A branch whose cosine leaves [−1, 1] by more than ``tolerance`` is out of reach; every solution is checked
    by forward kinematics (to 1e-6)."""
    targets = np.asarray(targets, dtype=float).reshape(-1, 4, 4)
    count = len(targets)
    rotation, position = targets[:, :3, :3], targets[:, :3, 3]
    wrist = position - D[5] * rotation[:, :, 2]  # origin of frame 5
    radius = np.hypot(wrist[:, 0], wrist[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.arccos(_clipped(D[3] / radius))
    psi = np.arctan2(wrist[:, 1], wrist[:, 0])
    shoulder = np.stack([psi + phi + math.pi / 2, psi - phi + math.pi / 2], axis=1)  # (k, 2)
    cos5 = (position[:, :1] * np.sin(shoulder) - position[:, 1:2] * np.cos(shoulder) - D[3]) / D[5]
    reachable = np.repeat((np.abs(cos5) <= 1 + tolerance) & (radius >= abs(D[3]) - tolerance)[:, None], 2, axis=1)
    theta1 = np.repeat(shoulder, 2, axis=1).ravel()  # shoulder × wrist: (4k,)
    theta5 = np.stack([np.arccos(_clipped(cos5)), -np.arccos(_clipped(cos5))], axis=2).ravel()
    rows = np.repeat(np.arange(count), 4)
    s1, c1, s5 = np.sin(theta1), np.cos(theta1), np.sin(theta5)
    r = rotation[rows]
    with np.errstate(divide="ignore", invalid="ignore"):
        theta6 = np.where(  # at the wrist singularity joints 4 and 6 align, and any split works
            np.abs(s5) < 1e-9,
            0.0,
            np.arctan2((-r[:, 0, 1] * s1 + r[:, 1, 1] * c1) / s5, (r[:, 0, 0] * s1 - r[:, 1, 0] * c1) / s5),
        )
    wrist_links = dh_transforms(np.stack([theta5, theta6], axis=1), np.array([4, 5]))
    wrist_chain = wrist_links[:, 0] @ wrist_links[:, 1]
    t14 = _rigid_inverse(dh_transforms(theta1, 0)) @ targets[rows] @ _rigid_inverse(wrist_chain)
    px, pz = t14[:, 0, 3], t14[:, 1, 3]
    reach_sq = px * px + pz * pz
    cos3 = (reach_sq - A[1] ** 2 - A[2] ** 2) / (2 * A[1] * A[2])
    reachable = reachable.ravel() & (np.abs(cos3) <= 1 + tolerance)
    branch = np.repeat(np.arange(4 * count), 2)  # × elbow: (8k,)
    theta3 = np.stack([np.arccos(_clipped(cos3)), -np.arccos(_clipped(cos3))], axis=1).ravel()
    with np.errstate(divide="ignore", invalid="ignore"):
        theta2 = np.arctan2(-pz[branch], -px[branch]) - np.arcsin(
            _clipped(-A[2] * np.sin(theta3) / np.sqrt(reach_sq[branch]))
        )
    arm_links = dh_transforms(np.stack([theta2, theta3], axis=1), np.array([1, 2]))
    t34 = _rigid_inverse(arm_links[:, 0] @ arm_links[:, 1]) @ t14[branch]
    theta4 = np.arctan2(t34[:, 1, 0], t34[:, 0, 0])
    joints = _wrap(np.stack([theta1[branch], theta2, theta3, theta4, theta5[branch], theta6[branch]], axis=1))
    valid = np.repeat(reachable, 2) & np.isfinite(joints).all(axis=1)
    valid[valid] &= np.isclose(forward_kinematics(joints[valid]), targets[rows[branch]][valid], atol=1e-6).all(
        axis=(1, 2)
    )
    return joints.reshape(count, 8, 6), valid.reshape(count, 8)


def inverse_kinematics(target: np.ndarray, tolerance: float = 1e-9) -> list[np.ndarray]:
    """All joint solutions (each in [−π, π)) whose flange pose is ``target`` (4×4, base frame); an empty list
    means the pose is out of reach (:func:`solve_branches`)."""
    joints, valid = solve_branches(target, tolerance)
    return list(joints[0][valid[0]])


def nearest_solution(solutions: list[np.ndarray] | np.ndarray, reference: np.ndarray = HOME_JOINTS) -> np.ndarray:
    """The joint solution nearest ``reference`` (sum of each joint's wrapped angle difference, radians)."""
    candidates = np.asarray(solutions, dtype=float)
    distances = np.abs(_wrap(candidates - reference)).sum(axis=1)
    return candidates[int(np.argmin(distances))]


def top_down_grasp_pose(position: np.ndarray, yaw: float | np.ndarray) -> np.ndarray:
    """The gripper frame of a top-down grasp in the world: origin at the fingertip centre, z down, x along
    the closing axis (world yaw ``yaw``); for positions (k, 3) and yaws (k,), the k frames (k, 4, 4)."""
    position = np.asarray(position, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    pose = np.zeros((*position.shape[:-1], 4, 4))
    pose[..., 0, 0], pose[..., 1, 0] = c, s
    pose[..., 0, 1], pose[..., 1, 1] = s, -c
    pose[..., 2, 2], pose[..., 3, 3] = -1.0, 1.0
    pose[..., :3, 3] = position
    return pose


def flange_target(grasp_pose_world: np.ndarray, mount: ArmMount) -> np.ndarray:
    """The flange pose, in the arm's base frame, that puts the fingertips at ``grasp_pose_world`` (4×4, or
    (k, 4, 4) for k poses)."""
    world_to_base, fingertips_to_flange = _mount_inverses(mount)
    return world_to_base @ grasp_pose_world @ fingertips_to_flange


@functools.cache
def _mount_inverses(mount: ArmMount) -> tuple[np.ndarray, np.ndarray]:
    """The inverses of ``mount``'s base pose and of its fingertip offset (4×4 each), computed once per mount."""
    tcp = np.eye(4)
    tcp[2, 3] = mount.tcp_offset
    inverses = np.linalg.inv(mount.base_pose()), np.linalg.inv(tcp)
    for inverse in inverses:
        inverse.setflags(write=False)  # shared by every call for this mount
    return inverses


def chain_solutions(joints: np.ndarray, valid: np.ndarray, start: np.ndarray = HOME_JOINTS) -> np.ndarray | int:
    """One joint solution per knot of a path from :func:`solve_branches` (``joints`` (k, 8, 6), each angle in
    [−π, π) as it gives them, radians; ``valid`` (k, 8)): the first knot's nearest ``start``, each later one
    nearest the one before (the sum of each joint's wrapped difference), unwrapped onto it so that no joint turns
    the long way round: (k, 6). Where a knot has no solution, the index of the first such knot instead."""
    missing = ~valid.any(axis=1)
    if missing.any():
        return int(np.argmax(missing))
    first = np.where(valid[0], np.abs(_wrap(joints[0] - start)).sum(axis=1), np.inf)
    turns = np.abs(joints[1:, None, :, :] - joints[:-1, :, None, :])  # both in [−π, π): under a full turn apart
    steps = np.minimum(turns, 2 * math.pi - turns).sum(axis=3)  # wrapped, (k-1, from, to)
    nearest_next = np.argmin(np.where(valid[1:, None, :], steps, np.inf), axis=2).tolist()  # (k-1, from)
    branches = [int(np.argmin(first))]
    for nearest in nearest_next:
        branches.append(nearest[branches[-1]])
    return np.unwrap(joints[np.arange(len(joints)), branches], axis=0)


class Ur5Driver:
    """The UR5's joint targets by inverse kinematics of the flange pose that puts the fingertips at the pose."""

    def __init__(self, mount: ArmMount) -> None:
        self.mount = mount

    def joints(self, pose: np.ndarray, near: np.ndarray | None = None) -> np.ndarray | None:
        """The IK solution nearest ``near`` (default: home), or None out of reach."""
        x, y, z, yaw = (float(v) for v in pose)
        joints, valid = solve_branches(flange_target(top_down_grasp_pose(np.array([x, y, z]), yaw), self.mount))
        if not valid[0].any():
            return None
        return nearest_solution(joints[0][valid[0]], HOME_JOINTS if near is None else near)

    def plan(
        self, approach: np.ndarray, at_grasp: np.ndarray, lifted: np.ndarray, steps: tuple[int, int], carry: np.ndarray
    ) -> TrialMotion | str:
        """The trial's motion (see :meth:`PoseDriver.plan`) from one batch of inverse kinematics
        (:func:`solve_branches`, :func:`chain_solutions`): the approach pose's solution nearest home, then knots
        along the motion, each nearest the one before and unwrapped onto it (no joint turns the long way round),
        with joint-space interpolation between them: :data:`IK_WAYPOINTS` along the descent and along the lift,
        and along the carry every :data:`FOLLOW_KNOT_STEPS`-th pose and the last."""
        carry = np.asarray(carry, dtype=float).reshape(-1, 4)
        carried = np.unique(np.r_[np.arange(FOLLOW_KNOT_STEPS - 1, len(carry), FOLLOW_KNOT_STEPS), len(carry) - 1])
        carried = carried[carried >= 0]
        descent_knots = straight_line(approach, at_grasp, IK_WAYPOINTS)
        lift_knots = straight_line(at_grasp, lifted, IK_WAYPOINTS)
        knots = np.vstack([approach, descent_knots, lift_knots, carry[carried]])
        parts = [APPROACH] + [GRASP_OR_LIFT] * (2 * IK_WAYPOINTS) + [CARRY] * len(carried)
        chain = chain_solutions(
            *solve_branches(flange_target(top_down_grasp_pose(knots[:, :3], knots[:, 3]), self.mount))
        )
        if isinstance(chain, int):
            return parts[chain]
        descent_end, lift_end = 1 + IK_WAYPOINTS, 1 + 2 * IK_WAYPOINTS
        along = np.arange(IK_WAYPOINTS + 1) / IK_WAYPOINTS  # the knots' fractions of a move, its start included
        return TrialMotion(
            chain[0],
            _interpolated(chain[:descent_end], along, np.arange(1, steps[0] + 1) / steps[0]),
            _interpolated(chain[descent_end - 1 : lift_end], along, np.arange(1, steps[1] + 1) / steps[1]),
            _interpolated(chain[lift_end - 1 :], np.r_[0.0, carried + 1.0], np.arange(1.0, len(carry) + 1.0)),
        )


def _interpolated(knots: np.ndarray, knot_times: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Joint targets at ``times``, linear in joint space between ``knots`` (m, 6) at ``knot_times``:
    (len(times), 6)."""
    return np.stack([np.interp(times, knot_times, knots[:, j]) for j in range(knots.shape[1])], axis=1)


class Ur5Robot:
    """A UR5 built from its DH table (capsule links, position-servoed joints), the gripper at its flange.

    Body i carries joint i about its z axis; body i+1 sits at ``Tz(d_i) Tx(a_i) Rx(α_i)`` in body i, so the
    flange is exactly the DH forward kinematics. Links collide with the table and the object, not with each
    other or the gripper. Gravity is compensated, as by the arm's own controller. Where the arm stands is
    ``SimConfig.mount`` (an :class:`~grasprefine.sim.config.ArmMount`).
    """

    name = "ur5"
    pose_joints = tuple(f"ur5_joint{i}" for i in range(1, 7))

    def add_to_scene(self, spec: mujoco.MjSpec, config: SimConfig) -> None:
        """The base, six links with their joints, the hand at the flange, the joint servos, the opening servo."""
        from grasprefine._mujoco import mujoco  # MuJoCo loads only when a MuJoCo scene is built

        hand = get_gripper(config.gripper)

        mount = config.mount
        parent = spec.worldbody.add_body(
            name="ur5_base",
            pos=list(mount.base_position),
            quat=[np.cos(mount.base_yaw / 2), 0, 0, np.sin(mount.base_yaw / 2)],
        )
        parent.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.06, 0.02],
            pos=[0, 0, 0.02],
            group=GRIPPER_GROUP,
            contype=ARM_LINKS,
            conaffinity=0,
            rgba=[0.4, 0.45, 0.5, 1],
        )
        for i in range(6):
            body = parent.add_body(name=f"ur5_link{i + 1}", gravcomp=1.0)
            if i > 0:
                body.pos = [A[i - 1], 0.0, D[i - 1]]
                body.quat = [np.cos(ALPHA[i - 1] / 2), np.sin(ALPHA[i - 1] / 2), 0, 0]
            body.add_joint(
                name=self.pose_joints[i],
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 0, 1],
                armature=0.1,
                damping=5.0,
                range=np.degrees(JOINT_LIMITS[i]).tolist(),  # MjSpec takes hinge ranges in degrees
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, A[i], 0, D[i]],
                size=[RADII[i], 0, 0],
                mass=MASSES[i],
                group=GRIPPER_GROUP,
                contype=ARM_LINKS,
                conaffinity=0,
                rgba=[0.55, 0.6, 0.65, 1],
            )
            parent = body
        palm = parent.add_body(
            name="gripper", pos=[A[5], 0.0, D[5] + mount.tcp_offset], quat=[0, 1, 0, 0], gravcomp=1.0
        )
        hand.add_hand(spec, palm, config)
        for i in range(6):
            kv = 2.0 * np.sqrt(SERVO_GAIN * JOINT_INERTIA[i])
            position_actuator(
                spec,
                f"servo_ur5_{i + 1}",
                mujoco.mjtTrn.mjTRN_JOINT,
                self.pose_joints[i],
                SERVO_GAIN,
                kv,
                TORQUE_LIMITS[i],
            )
        hand.add_opening_actuator(spec, config)

    def driver(self, config: SimConfig) -> Ur5Driver:
        """Inverse kinematics for the arm mounted at ``config.mount``."""
        return Ur5Driver(config.mount)


UR5 = Ur5Robot()
"""The UR5 arm."""
