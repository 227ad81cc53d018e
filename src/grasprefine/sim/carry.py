"""What happens to a held object after the hold: it is carried aside (transport), then shaken (tugs).

A world (:mod:`grasprefine.sim.worlds`) may add these phases to every trial, after the paper's lift and hold.
The transport is a motion of the fingertip centre, sampled once per physics step
(:meth:`TransportConfig.offsets`), that every engine follows with the same pose servos as the lift; the shake
is a sequence of forces on the object (:meth:`ShakeConfig.tugs`) while the arm holds still. The trial then
says in which phase a lost object was lost (:data:`PHASES_OF_A_TRIAL`, ``TrialResult.lost_in``). Nothing here
imports a physics engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LIFT, HOLD, TRANSPORT, SHAKE = "lift", "hold", "transport", "shake"
PHASES_OF_A_TRIAL = (LIFT, HOLD, TRANSPORT, SHAKE)
"""The phases in which a grasped object can be lost, in the order a trial runs them (the descent and the close
come before the object is held)."""
DESCENT, CLOSE = "descent", "close"
"""The phases before the object is held (named where the physics became unstable in them)."""


@dataclass(frozen=True)
class TransportConfig:
    """A straight, level move of the held object, as an arm's linear move to a place pose.

    The fingertip centre accelerates at ``acceleration`` to ``speed``, cruises, and decelerates to rest
    ``distance`` away (a trapezoidal speed profile, as a UR controller's ``movel``; triangular when the
    distance is too short to reach ``speed``). The speed and acceleration are the defaults of ``movel`` in
    Universal Robots' URScript (``movel(pose, a=1.2, v=0.25)``), what a UR5 program moves the tool with unless it
    says otherwise. The distance, 0.3 m, takes the object from the table's centre to a place pose within the
    UR5's reach from its mount (:class:`~grasprefine.sim.config.ArmMount`); the loads on the grip are in the
    accelerations (1.2 m/s², 0.12 g), which a longer move does not raise.

    Attributes:
        distance: length of the move, metres.
        speed: cruise speed, m/s.
        acceleration: acceleration and deceleration, m/s².
        direction_deg: direction of the move in the table plane, degrees from world +x towards +y.
        settle_time: still at the end before the next phase, seconds.
    """

    distance: float = 0.3
    speed: float = 0.25
    acceleration: float = 1.2
    direction_deg: float = 0.0
    settle_time: float = 0.1

    def __post_init__(self) -> None:
        for name in ("distance", "speed", "acceleration"):
            if getattr(self, name) <= 0:
                raise ValueError(f"transport {name} must be positive, got {getattr(self, name)}")
        if self.settle_time < 0:
            raise ValueError(f"transport settle_time must be non-negative, got {self.settle_time}")

    def offsets(self, dt: float) -> np.ndarray:
        """Fingertip displacement from the start of the move at every step of ``dt`` seconds, (steps, 3) metres;
        the last rows hold the end for ``settle_time``."""
        peak = min(self.speed, math.sqrt(self.distance * self.acceleration))  # triangular if the move is short
        ramp = peak / self.acceleration
        cruise = (self.distance - peak * ramp) / peak
        duration = 2 * ramp + cruise
        t = np.arange(1, math.ceil(duration / dt) + 1) * dt
        t = np.minimum(t, duration)
        rising = 0.5 * self.acceleration * np.minimum(t, ramp) ** 2
        cruising = peak * np.clip(t - ramp, 0.0, cruise)
        falling_t = np.clip(t - ramp - cruise, 0.0, ramp)
        falling = peak * falling_t - 0.5 * self.acceleration * falling_t**2
        along = rising + cruising + falling
        along = np.concatenate([along, np.full(round(self.settle_time / dt), self.distance)])
        heading = math.radians(self.direction_deg)
        return np.stack([along * math.cos(heading), along * math.sin(heading), np.zeros_like(along)], axis=1)


@dataclass(frozen=True)
class ShakeConfig:
    """The shake test of published grasp benchmarks: the arm holds still while the held object is tugged in
    turn in several directions, each tug a force of ``tug_g`` times the object's weight at its centre of mass.

    The directions are GraspDataGen's (the grasp simulator behind NVIDIA's GraspGen: ``grasp_sim.py``, its
    ``force_magnitude`` 1 g and default tug sequence of 0.5 s each), in the gripper's frame: straight out of the
    hand along the approach axis, then tilted towards either side of the closing axis and of the axis across
    the jaws (``(0, 0, 1)``, ``(0, ±2, 1)``, ``(±2, 0, 1)``, normalised; x the closing axis, z the approach
    axis pointing from the palm to the fingertips). GraspDataGen tugs with gravity off; here gravity stays on,
    so every tug adds to the object's weight, which already pulls it out of a top-down grasp.

    Attributes:
        tug_g: each tug's force as a multiple of the object's weight (mass × |gravity|).
        tug_time: how long each tug pulls, seconds.
        directions: the tugs' directions in the gripper's frame (any length; normalised when applied).
        settle_time: still, untugged, at the end before the trial is judged, seconds.
    """

    tug_g: float = 1.0
    tug_time: float = 0.5
    directions: tuple[tuple[float, float, float], ...] = ((0, 0, 1), (0, 2, 1), (0, -2, 1), (2, 0, 1), (-2, 0, 1))
    settle_time: float = 0.1

    def __post_init__(self) -> None:
        if self.tug_g <= 0 or self.tug_time <= 0 or self.settle_time < 0:
            raise ValueError("shake tug_g and tug_time must be positive and settle_time non-negative")
        if not self.directions or any(not any(d) for d in self.directions):
            raise ValueError(f"shake directions must be non-zero vectors, got {self.directions}")

    def tugs(self, yaw: float, weight: float) -> np.ndarray:
        """The tug forces in the world frame for a top-down grasp whose closing axis is at ``yaw`` radians,
        on an object of ``weight`` newtons, (len(directions), 3) newtons."""
        closing = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        approach = np.array([0.0, 0.0, -1.0])  # palm to fingertips, straight down
        in_hand = np.array(self.directions, dtype=float)
        in_hand /= np.linalg.norm(in_hand, axis=1, keepdims=True)
        return self.tug_g * weight * (in_hand @ np.stack([closing, across, approach]))
