"""What a gripper provides, and the MuJoCo parts every gripper and robot share (geom groups, contacts, servos).

Each gripper is one module providing a :class:`Gripper`; adding one means one module and one entry in
:data:`grasprefine.grippers.GRIPPERS`. MuJoCo is imported only when a scene is built.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from grasprefine._mujoco import mujoco
    from grasprefine.sim.config import SimConfig

GRIPPER_GROUP = 3
"""Geom group of the robot and the hand, hidden from the overhead camera."""
ARM_AND_HAND = 3
"""Collision bits of the table and object: they collide with the hand (bit 1) and with arm links (bit 2),
which collide with nothing else."""
ARM_LINKS = 2
"""Collision type of arm links (bit 2): they touch the table and the object only."""


@dataclass(frozen=True)
class GripperConfig:
    """A parallel-jaw gripper's dimensions, forces and servos (``SimConfig.gripper``); the defaults are the
    RG2-like hand's (OnRobot RG2: 0–110 mm stroke, 3–40 N grip force).

    Attributes:
        model: the gripper of :data:`grasprefine.grippers.GRIPPERS` whose hand is built (``rg2``); its grip
            force range is checked when a scene is built (:meth:`Gripper.check`).
        max_opening: largest jaw opening between the pads' inner faces, metres.
        grip_force: force of each finger when squeezing, newtons (the RG2: 3–40).
        closing_speed: rate at which the free opening shrinks when closing, m/s; set by the finger damping.
        position_gain: stiffness of the palm's x/y/z position servo, N/m.
        yaw_gain: stiffness of the palm's yaw servo, N·m/rad.
        palm_force_limit: largest force of the palm's x/y/z servo, newtons.
        pad_size: pad thickness along the closing axis, width across it, and height, metres.
        pad_friction: sliding, torsional and rolling friction of the pads (pad contacts use condim 4); under
            the ``object`` friction model it applies only to contacts that do not involve the object.
        finger_length: from the fingertips to the palm's underside, metres.
        palm_size: palm box sides (x along the closing axis, y, z), metres.
        palm_mass: kilograms (gravity-compensated).
        finger_mass: kilograms each (gravity-compensated).
    """

    model: str = "rg2"
    max_opening: float = 0.110
    grip_force: float = 20.0
    closing_speed: float = 0.2
    position_gain: float = 4000.0
    yaw_gain: float = 30.0
    palm_force_limit: float = 80.0
    pad_size: tuple[float, float, float] = (0.008, 0.022, 0.035)
    pad_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    finger_length: float = 0.07
    palm_size: tuple[float, float, float] = (0.14, 0.04, 0.05)
    palm_mass: float = 0.6
    finger_mass: float = 0.05

    def __post_init__(self) -> None:
        if self.grip_force <= 0:
            raise ValueError(f"grip_force must be positive (N), got {self.grip_force}")
        if not 0.0 < self.max_opening <= 0.3:
            raise ValueError(f"max_opening must be in (0, 0.3] metres, got {self.max_opening}")
        if self.closing_speed <= 0:
            raise ValueError(f"closing_speed must be positive (m/s), got {self.closing_speed}")

    @property
    def hand_length(self) -> float:
        """From the fingertips to the top of the palm, where an arm's flange holds the hand, metres (the RG2's
        0.12, the 2F-85's 0.145: what ``SimConfig.mount.tcp_offset`` is for this hand)."""
        return round(self.finger_length + self.palm_size[2], 6)

    @property
    def finger_damping(self) -> float:
        """Damping of each finger joint, N·s/m: the saturated grip force moves a free finger at half the
        closing speed (both fingers together shrink the opening at ``closing_speed``)."""
        return self.grip_force / (self.closing_speed / 2.0)


@dataclass(frozen=True)
class Gripper(ABC):
    """A parallel-jaw gripper: its datasheet figures, and its MuJoCo hand and opening servo, sized by
    ``SimConfig.gripper`` (a module subclasses it, or makes a
    :class:`~grasprefine.grippers.parallel.ParallelPadGripper` from its figures).

    Attributes:
        name: its name in :data:`grasprefine.grippers.GRIPPERS` and ``GripperConfig.model``.
        description: one line for help texts (model, stroke, force).
        force_range: the grip forces its datasheet gives, newtons (least, most).
        config: its datasheet settings (what ``--gripper NAME`` puts in ``SimConfig.gripper``).
    """

    name: str
    description: str
    force_range: tuple[float, float]
    config: GripperConfig

    @abstractmethod
    def add_hand(self, spec: mujoco.MjSpec, palm: mujoco.MjsBody, config: SimConfig) -> None:
        """Palm, fingers and pads under ``palm`` (its frame: the fingertip centre, z up, closing axis x), and a
        tendon ``opening`` summing the finger joints (the distance between the pads' inner faces, metres)."""

    @abstractmethod
    def add_opening_actuator(self, spec: mujoco.MjSpec, config: SimConfig) -> None:
        """The opening servo on the ``opening`` tendon (the scene's last actuator)."""


def check_grip_force(gripper: Gripper, config: GripperConfig) -> None:
    """Raise a ValueError naming the setting (``grip_force 50: …``) unless ``config.grip_force`` is within
    ``gripper``'s datasheet range."""
    low, high = gripper.force_range
    if not low <= config.grip_force <= high:
        raise ValueError(
            f"grip_force {config.grip_force:g}: outside the {gripper.name}'s datasheet range, {low:g}–{high:g} N"
        )


def set_contact(geom: mujoco.MjsGeom, config: SimConfig, friction: tuple[float, float, float]) -> None:
    """Give ``geom`` the scene's stiff contact settings, ``friction`` (sliding, torsional, rolling) and condim 4."""
    geom.friction = list(friction)
    geom.solref = list(config.physics.solref)
    geom.solimp = [*config.physics.solimp, 0.5, 2.0]  # + MuJoCo's default midpoint and power
    geom.condim = 4


def position_actuator(
    spec: mujoco.MjSpec, name: str, trntype: int, target: str, kp: float, kv: float, force: float
) -> None:
    """A force-limited position servo on ``target``: stiffness ``kp`` (N/m or N·m/rad), damping ``kv``, ±``force``."""
    from grasprefine._mujoco import mujoco

    actuator = spec.add_actuator(name=name, trntype=trntype, target=target)
    actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    actuator.gainprm[0] = kp
    actuator.biasprm[1] = -kp
    actuator.biasprm[2] = -kv
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = [-force, force]
