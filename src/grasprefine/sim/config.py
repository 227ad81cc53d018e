"""Typed settings of the simulator: physics, gripper, camera, trial execution and perturbations.

The defaults are the stable, realistic settings measured for MuJoCo (see ``docs/simulator.md``): a 2 ms
timestep, ``implicitfast`` integration, the Newton solver with an elliptic friction cone, stiff contacts and
pads with torsional friction. Looser settings let the pads sink into objects and flip grasp labels.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from grasprefine.grippers.base import GripperConfig
from grasprefine.sim.worlds import DEFAULT_WORLD, DROP_POSES, WORLDS, World


@dataclass(frozen=True)
class PhysicsConfig:
    """MuJoCo solver and contact settings, applied to every geom of the scene.

    Attributes:
        timestep: seconds; 4–5 ms lets the pads sink 24–35 mm into objects.
        integrator: MuJoCo integrator name.
        solver: MuJoCo constraint solver name.
        cone: friction cone, ``elliptic`` or ``pyramidal``.
        impratio: frictional-to-normal impedance ratio (higher: less creep below the friction limit); None:
            the world's (:attr:`grasprefine.sim.worlds.World.impratio`, resolved by :attr:`SimConfig.impratio`).
        iterations: solver iterations per step.
        friction: sliding, torsional and rolling friction of the table, and of the object under the
            ``uniform`` friction model (the ``paper`` world); under ``object`` the object's material decides.
        solref: contact time constant (s) and damping ratio.
        solimp: contact impedance (dmin, dmax, width in metres).
        gravity: m/s² along world z.
    """

    timestep: float = 0.002
    integrator: str = "implicitfast"
    solver: str = "newton"
    cone: str = "elliptic"
    impratio: float | None = None
    iterations: int = 50
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    gravity: float = -9.81

    def __post_init__(self) -> None:
        if self.impratio is not None and not self.impratio > 0:
            raise ValueError(f"impratio must be positive (or unset: the world's), got {self.impratio}")


@dataclass(frozen=True)
class CameraConfig:
    """The overhead RGB-D camera.

    Attributes:
        width: image width, pixels.
        height: image height, pixels.
        fovy_deg: vertical field of view, degrees.
        height_m: camera height above the table centre, metres.
        backend: ``auto`` (OpenGL, falling back to ray casting when no GL context can be made), ``gl`` or
            ``raycast`` (GL-free depth and mask by ``mj_multiRay``; the RGB image is then shaded from depth).
    """

    width: int = 640
    height: int = 480
    fovy_deg: float = 45.0
    height_m: float = 0.7
    backend: str = "auto"

    def __post_init__(self) -> None:
        if self.backend not in ("auto", "gl", "raycast"):
            raise ValueError(f"camera backend must be auto, gl or raycast, got {self.backend!r}")


@dataclass(frozen=True)
class SceneConfig:
    """Table and object placement.

    Attributes:
        drop_height: gap between the table and the object's lowest point before it is dropped, metres.
        settle_speed: the object is at rest when no point of it moves faster than this, m/s.
        settle_min_time: shortest settling time, seconds.
        settle_max_time: the object must come to rest within this time, seconds, or loading fails.
        table_size: half-sizes of the visible table, metres (its collision plane is infinite).
        drop_pose: how the object is turned before it is dropped, one of
            :data:`~grasprefine.sim.worlds.DROP_POSES`; None: the world's. An object reconstructed from a capture
            is dropped ``as_loaded``: it must rest as it was seen.
    """

    drop_height: float = 0.005
    settle_speed: float = 1e-3
    settle_min_time: float = 0.2
    settle_max_time: float = 5.0
    table_size: tuple[float, float] = (0.6, 0.6)
    drop_pose: str | None = None

    def __post_init__(self) -> None:
        if self.drop_pose is not None and self.drop_pose not in DROP_POSES:
            raise ValueError(f"drop_pose must be one of {', '.join(DROP_POSES)} (or unset: the world's)")


@dataclass(frozen=True)
class TrialConfig:
    """How one grasp trial is executed and judged.

    Attributes:
        grasp_depth: fingertips go this far below the object's top under the jaws, metres.
        table_clearance: fingertips never go lower than this above the table, metres.
        approach_clearance: the descent starts this far above the object's highest point, metres.
        descend_speed: m/s.
        close_timeout_margin: extra closing time beyond opening/closing_speed, seconds.
        lift_height: metres (≥ 0.1 as the paper's "appropriate height").
        lift_speed: m/s.
        hold_time: seconds held at the top before measuring.
        success_lift_fraction: the object's rise must reach this fraction of ``lift_height`` for success.
        dropped_lift: a failed trial whose object rose at least this much at some point is ``dropped``, metres.
        min_final_opening: fingers closer than this hold nothing, metres.
        stable_rotation_deg: a successful trial with more rotation than this is ``lifted_rotated``, degrees.
        max_object_speed: faster than this the physics is deemed to have blown up, m/s.
        position_jitter: trial perturbation of the grasp centre, uniform ± this, metres (per axis x, y).
        yaw_jitter_deg: trial perturbation of the grasp yaw, uniform ± this, degrees.
        friction_jitter: trial perturbation of pad and object friction, factor uniform in 1 ± this.
    """

    grasp_depth: float = 0.02
    table_clearance: float = 0.003
    approach_clearance: float = 0.015
    descend_speed: float = 0.25
    close_timeout_margin: float = 0.25
    lift_height: float = 0.1
    lift_speed: float = 0.2
    hold_time: float = 0.5
    success_lift_fraction: float = 0.5
    dropped_lift: float = 0.02
    min_final_opening: float = 0.002
    stable_rotation_deg: float = 10.0
    max_object_speed: float = 5.0
    position_jitter: float = 0.001
    yaw_jitter_deg: float = 1.0
    friction_jitter: float = 0.1


@dataclass(frozen=True)
class UncertaintyModel:
    """What is uncertain when a grasp planned on the overhead image is executed: the model behind robust success.

    Each sample (:meth:`grasprefine.sim.Perturbation.draw_robust`) draws every quantity independently and
    uniformly from its range, seeded by (seed, sample index) only, so any grasp meets the same samples and a
    sample can be cached. Uniform, bounded ranges keep every sample physically plausible (a Gaussian tail can
    push friction or mass to zero). The defaults are the ones behind the figures of ``docs/benchmarks.md``
    (best geometric candidate 90 %, DQN-refined grasp 64 % success); ``docs/robust.md`` gives the reasoning.

    Attributes:
        object_position: the object moved from its resting pose by uniform ± this along world x and y, metres.
            Covers pose-estimation and hand-eye calibration errors of a few millimetres (a UR5 repeats to
            ±0.1 mm, but camera-to-robot calibration is typically off by 1–5 mm); Dex-Net 2.0 (Mahler et al.
            2017) likewise perturbs the object pose on the millimetre-to-centimetre scale.
        object_yaw_deg: the object turned about world z by uniform ± this, degrees (a flat move of the
            resting object; orientation errors of a segmented top view are a few degrees).
        friction_scale: factor on the sliding friction of the pads and the object, uniform in this range.
            Dex-Net 2.0 draws the friction coefficient from a Gaussian of mean 0.5 and standard deviation 0.1
            (±20 % at 1σ, ±40 % at 2σ); 0.5–1.5× around the scene's friction 1.0 covers that relative spread
            and reaches the real pad-on-object frictions of 0.5–0.7.
        mass_scale: factor on the object's mass and inertia, uniform in this range (a mesh's density is a
            guess: household objects of one shape range over a factor of several in mass).
        execution_position: the grasp executed off by uniform ± this along world x and y, metres (one pixel
            of the overhead camera is ≈ 1 mm on the table, plus the arm's and the depth image's errors).
        execution_yaw_deg: the grasp executed turned by uniform ± this, degrees.
    """

    object_position: float = 0.005
    object_yaw_deg: float = 5.0
    friction_scale: tuple[float, float] = (0.5, 1.5)
    mass_scale: tuple[float, float] = (0.5, 2.0)
    execution_position: float = 0.002
    execution_yaw_deg: float = 2.0

    def __post_init__(self) -> None:
        for name in ("object_position", "object_yaw_deg", "execution_position", "execution_yaw_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")
        for name in ("friction_scale", "mass_scale"):
            low, high = getattr(self, name)
            if not 0 < low <= high:
                raise ValueError(f"{name} must be a range 0 < low <= high, got {getattr(self, name)}")

    @functools.cached_property
    def digest(self) -> str:
        """Stable hash of the model (part of the key of a cached robust sample)."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ArmMount:
    """Where an arm that carries the gripper stands, and how the gripper hangs from its flange (any arm of
    :data:`grasprefine.robots.ROBOTS`; the floating gripper ignores it).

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


@dataclass(frozen=True)
class SimConfig:
    """All simulator settings in one place.

    Attributes:
        robot: a name of :data:`grasprefine.robots.ROBOTS`: ``floating`` (the gripper on x/y/z/yaw servos,
            fast) or ``ur5`` (the gripper at a UR5's flange, moved by inverse kinematics); checked when a
            simulator is built (:func:`grasprefine.robots.get_robot`).
        mount: where an arm stands and how the gripper hangs from it (arms only, e.g. ``robot = "ur5"``).
        engine: the physics engine that runs the trials, a name of :data:`grasprefine.sim.engines.ENGINES`
            (``mujoco`` or ``pybullet``); checked when a simulator is built
            (:func:`~grasprefine.sim.engines.make_engine`).
        world: a name of :data:`grasprefine.sim.worlds.WORLDS`: ``paper`` (the original lenient
            settings, bit-identical) or ``realistic`` (sourced materials, the object's friction on every contact,
            a modelled depth sensor, resting-face drop); see :attr:`settings`.
    """

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    robot: str = "floating"
    mount: ArmMount = field(default_factory=ArmMount)
    world: str = DEFAULT_WORLD
    engine: str = "mujoco"

    def __post_init__(self) -> None:
        if self.world not in WORLDS:
            raise ValueError(f"world must be one of {', '.join(map(repr, WORLDS))}, got {self.world!r}")

    @property
    def settings(self) -> World:
        """What the world decides: friction model, material defaults, depth sensor, drop and settling."""
        return WORLDS[self.world]

    @property
    def impratio(self) -> float:
        """MuJoCo's frictional-to-normal impedance ratio: ``physics.impratio`` when set, else the world's."""
        return self.settings.impratio if self.physics.impratio is None else self.physics.impratio

    @property
    def drop_pose(self) -> str:
        """How the object is turned before it is dropped: ``scene.drop_pose`` when set, else the world's."""
        return self.settings.drop_pose if self.scene.drop_pose is None else self.scene.drop_pose

    def to_dict(self) -> dict:
        """Plain nested dictionary of every setting, ``physics.impratio`` resolved (:attr:`impratio`), so a
        setting left to the world and the same value written out are one setting."""
        data = asdict(self)
        data["physics"]["impratio"] = self.impratio
        data["scene"]["drop_pose"] = self.drop_pose
        return data

    @functools.cached_property
    def digest(self) -> str:
        """Stable hash of every setting that can change a simulated result (the camera backend excluded).

        The world's settings (not only its name) are hashed unless it is ``paper``, the engine unless it is
        ``mujoco`` and the gripper's model unless it is ``rg2``, so digests made before worlds, engines and
        gripper models were settings stay valid, and a changed world, another engine or gripper gets new ones.
        """
        data = self.to_dict()
        data["camera"].pop("backend")
        if data["scene"]["drop_pose"] == self.settings.drop_pose:  # the world's: hashed with it, as before the setting
            data["scene"].pop("drop_pose")
        data["ur5"] = data.pop("mount")  # the setting's name when the recorded digests were made
        if data["gripper"]["model"] == "rg2":  # the only gripper when the recorded digests were made
            data["gripper"].pop("model")
        if data["engine"] == "mujoco":
            data.pop("engine")
        if self.world == "paper":
            data.pop("world")
        else:
            data["world"] = asdict(self.settings)
            data["world"].pop("objective")  # what a command judges by, not what is simulated
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
