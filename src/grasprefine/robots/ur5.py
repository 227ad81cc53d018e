"""UR5 kinematics from its published standard Denavit–Hartenberg parameters, and the arm's mounting.

Forward kinematics gives the flange pose in the arm's base frame; inverse kinematics is the closed form for
UR arms (Hawkins 2013, "Analytic inverse kinematics for the Universal Robots UR-5/UR-10"), up to eight
solutions. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
"""d_i, metres."""
A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
"""a_i, metres."""
ALPHA = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])
"""α_i, radians."""
JOINT_LIMITS = np.array([[-2 * math.pi, 2 * math.pi]] * 6)
"""UR5 joint limits (±360° on every joint), radians."""


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform ``Rz(θ) Tz(d) Tx(a) Rx(α)``."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
    )


def forward_kinematics(joints: np.ndarray) -> np.ndarray:
    """The flange pose (4×4) in the base frame for six joint angles."""
    pose = np.eye(4)
    for i, theta in enumerate(np.asarray(joints, dtype=float)):
        pose = pose @ dh_transform(theta, D[i], A[i], ALPHA[i])
    return pose


def link_poses(joints: np.ndarray) -> list[np.ndarray]:
    """Poses of the base and of each link frame 1…6, for building a model or drawing the arm."""
    poses, pose = [np.eye(4)], np.eye(4)
    for i, theta in enumerate(np.asarray(joints, dtype=float)):
        pose = pose @ dh_transform(theta, D[i], A[i], ALPHA[i])
        poses.append(pose)
    return poses


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def inverse_kinematics(target: np.ndarray, tolerance: float = 1e-9) -> list[np.ndarray]:
    """All joint solutions (each in (−π, π]) whose flange pose is ``target`` (4×4, base frame).

    An empty list means the pose is out of reach.
    """
    target = np.asarray(target, dtype=float)
    wrist = target @ np.array([0.0, 0.0, -D[5], 1.0])  # origin of frame 5
    radius = math.hypot(wrist[0], wrist[1])
    if radius < abs(D[3]) - tolerance:
        return []
    psi = math.atan2(wrist[1], wrist[0])
    phi = math.acos(max(-1.0, min(1.0, D[3] / radius)))
    inverse = np.linalg.inv(target)
    solutions = []
    for theta1 in (psi + phi + math.pi / 2, psi - phi + math.pi / 2):
        s1, c1 = math.sin(theta1), math.cos(theta1)
        cos5 = (target[0, 3] * s1 - target[1, 3] * c1 - D[3]) / D[5]
        if abs(cos5) > 1 + tolerance:
            continue
        for theta5 in (math.acos(max(-1.0, min(1.0, cos5))), -math.acos(max(-1.0, min(1.0, cos5)))):
            s5 = math.sin(theta5)
            if abs(s5) < 1e-9:
                theta6 = 0.0  # wrist singularity: joints 4 and 6 align, any split works
            else:
                theta6 = math.atan2(
                    (-inverse[1, 0] * s1 + inverse[1, 1] * c1) / s5, (inverse[0, 0] * s1 - inverse[0, 1] * c1) / s5
                )
            t01 = dh_transform(theta1, D[0], A[0], ALPHA[0])
            t45 = dh_transform(theta5, D[4], A[4], ALPHA[4])
            t56 = dh_transform(theta6, D[5], A[5], ALPHA[5])
            t14 = np.linalg.inv(t01) @ target @ np.linalg.inv(t45 @ t56)
            px, pz = t14[0, 3], t14[1, 3]
            reach_sq = px * px + pz * pz
            cos3 = (reach_sq - A[1] ** 2 - A[2] ** 2) / (2 * A[1] * A[2])
            if abs(cos3) > 1 + tolerance:
                continue
            for theta3 in (math.acos(max(-1.0, min(1.0, cos3))), -math.acos(max(-1.0, min(1.0, cos3)))):
                theta2 = math.atan2(-pz, -px) - math.asin(
                    max(-1.0, min(1.0, -A[2] * math.sin(theta3) / math.sqrt(reach_sq)))
                )
                t13 = dh_transform(theta2, D[1], A[1], ALPHA[1]) @ dh_transform(theta3, D[2], A[2], ALPHA[2])
                t34 = np.linalg.inv(t13) @ t14
                theta4 = math.atan2(t34[1, 0], t34[0, 0])
                joints = np.array([_wrap(v) for v in (theta1, theta2, theta3, theta4, theta5, theta6)])
                if np.allclose(forward_kinematics(joints), target, atol=1e-6):
                    solutions.append(joints)
    return solutions


@dataclass(frozen=True)
class Ur5Mount:
    """Where the UR5 stands, and how the RG2 hangs from its flange.

    Attributes:
        base_position: the arm's base origin in the world frame, metres (beside the table, on its plane).
        base_yaw: rotation of the base frame about world z, radians.
        tcp_offset: fingertip centre from the flange along the tool's z axis, metres (the floating gripper's
            fingers plus palm).
    """

    base_position: tuple[float, float, float] = (0.0, -0.45, 0.0)
    base_yaw: float = math.pi / 2
    tcp_offset: float = 0.12

    def base_pose(self) -> np.ndarray:
        """The base frame in the world frame (4×4)."""
        c, s = math.cos(self.base_yaw), math.sin(self.base_yaw)
        pose = np.eye(4)
        pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        pose[:3, 3] = self.base_position
        return pose


def top_down_grasp_pose(position: np.ndarray, yaw: float) -> np.ndarray:
    """The gripper frame of a top-down grasp in the world: origin at the fingertip centre, z down, x along
    the closing axis (world yaw ``yaw``)."""
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:3, 0] = [c, s, 0.0]
    pose[:3, 1] = [s, -c, 0.0]
    pose[:3, 2] = [0.0, 0.0, -1.0]
    pose[:3, 3] = position
    return pose


def flange_target(grasp_pose_world: np.ndarray, mount: Ur5Mount) -> np.ndarray:
    """The flange pose, in the arm's base frame, that puts the fingertips at ``grasp_pose_world``."""
    tcp = np.eye(4)
    tcp[2, 3] = mount.tcp_offset
    return np.linalg.inv(mount.base_pose()) @ grasp_pose_world @ np.linalg.inv(tcp)


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    m = np.asarray(rotation, dtype=float)[:3, :3]
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)
