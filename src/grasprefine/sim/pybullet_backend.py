"""The same scene and grasp in PyBullet: a second physics engine, a peer of MuJoCo (``--engine pybullet``).

An :class:`~grasprefine.sim.engine.Engine` that imports no MuJoCo: it settles the object, images it from above
by casting one ray per pixel centre of the same camera model (exact depth along the optical axis, the object's
mask; the RGB image is shaded from height, as MuJoCo's GL-free fallback does), and runs trials. The object (its
convex pieces, mass, centre of mass and inertia, and where it is dropped), the table, the floating gripper's
dimensions, masses, servo limits, grip force and closing speed, the park pose and the trial's phases are those
of the MuJoCo simulator (:mod:`grasprefine.sim.trial`, :mod:`grasprefine.robots.floating`); the grasp is the same
:class:`WorldGrasp`, checked by the same :func:`simulation_error` and judged by the same :func:`judge`.
PyBullet models the floating gripper whatever ``SimConfig.robot`` says. Its ``restoreState`` is not
reproducible, so every trial builds a fresh client and settles the object again (deterministic). Bullet
multiplies the two frictions of a contact (MuJoCo takes the larger, or the object's under the ``object``
friction model), so a trial's friction factor scales the object's friction only. Under the ``object`` friction
model the pads and the table have coefficients 1, so every product is the object's own (sliding, spinning,
rolling) friction, as in MuJoCo; under ``uniform`` the table has ``PhysicsConfig.friction`` and the pads
``GripperConfig.pad_friction``. The mass factor scales the object's mass and inertia, and an object move is applied
to the settled object, as in MuJoCo. Closing lasts a fixed time (no stop test, unlike MuJoCo's). Bullet pads every
convex piece with a 1 mm collision margin: an object rests 1 mm higher than in MuJoCo and its top images 2 mm
higher (the rays hit the margin, which is also what the pads touch).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grasprefine.geometry import matrix_to_quaternion, min_caliper_width, quat_geodesic_angle
from grasprefine.objects import ObjectConfig, ObjectModel, load_object
from grasprefine.robots.floating import YAW_FORCE_LIMIT
from grasprefine.sim.camera import OverheadImage, camera_model, pixel_rays
from grasprefine.sim.carry import HOLD, LIFT, SHAKE, TRANSPORT, ShakeConfig
from grasprefine.sim.config import SimConfig
from grasprefine.sim.engine import Engine, SettleReport
from grasprefine.sim.trial import (
    PARK_HEIGHT,
    PHASES,
    Measurement,
    Perturbation,
    drop_pose,
    holding,
    judge,
    risen,
    simulation_error,
)
from grasprefine.types import CameraModel, SimulationError, TrialResult, WorldGrasp

_FRICTION_SOURCES = ("friction", "spinning_friction", "rolling_friction")

TIMESTEP = 1.0 / 240.0
"""PyBullet's default step, seconds (2 ms makes it ≈ 2× slower again without changing the labels much)."""
FAR = 2.0
"""Length of the overhead camera's rays along the optical axis, metres (past the table)."""
RAY_BATCH = 8192
"""Rays per ``rayTestBatch`` call (PyBullet answers at most 16,383 at once)."""
OBJECT_RGB = np.array([0.8, 0.45, 0.25])
TABLE_RGB = np.array([0.6, 0.6, 0.6])
"""Colours of the object and the table in the overhead RGB image (shaded by height)."""
SETTLE_RADIUS = 0.1
"""Settling ends when ``|v| + |ω| × this`` (m/s) is below ``settle_speed``: a fixed lever arm, metres, where
MuJoCo's settling uses the object's own largest radius."""

_X, _Y, _Z, _YAW, _LEFT, _RIGHT = range(6)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to standard output (file descriptor 1) for the duration."""
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with Path(os.devnull).open("w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
            libc.fflush(None)  # C's buffered output goes to /dev/null too
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _quat_xyzw_to_wxyz(q: tuple[float, float, float, float]) -> np.ndarray:
    return np.array([q[3], q[0], q[1], q[2]])


class PyBulletGraspSimulator(Engine):
    """One object settled and imaged in PyBullet, ready for grasp trials (``pybullet`` is a dependency).

    Args:
        obj: an object specification string (see :func:`grasprefine.objects.load_object`) or a loaded model
            (the same one the MuJoCo simulator uses).
        config: simulator settings (gripper, camera, scene and trial settings are shared with MuJoCo).
        object_config: how to load ``obj`` when it is a string (default: the world's material defaults).

    Raises:
        ObjectError: the object cannot be loaded.
        SimulationError: the object never comes to rest, falls through the table or leaves the camera's view.
    """

    def __init__(
        self, obj: str | ObjectModel, config: SimConfig | None = None, object_config: ObjectConfig | None = None
    ) -> None:
        self.config = config or SimConfig()
        if isinstance(obj, str):
            obj = load_object(obj, object_config or ObjectConfig(materials=self.config.settings.materials))
        self.object = obj
        self._folder = tempfile.TemporaryDirectory(prefix="grasprefine-pybullet-")
        self._meshes = []
        for index, hull in enumerate(obj.hulls):
            path = Path(self._folder.name) / f"piece_{index}.obj"
            lines = [f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in hull.vertices]
            lines += [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in hull.faces]
            path.write_text("".join(lines))
            self._meshes.append(str(path))
        self.camera = camera_model(self.config.camera)
        with self._client() as (client, pybullet):
            scene = _Trial(client, pybullet, self, None, Perturbation())
            self.settle = scene.settle()
            scene.check_on_table()
            client.removeBody(scene.gripper)  # the idle gripper is hidden from the camera, as in MuJoCo
            self.image = scene.overhead(self.camera)
            self._min_width = min_caliper_width(scene.object_points()[:, :2])[0]

    @contextlib.contextmanager
    def _client(self) -> Iterator[tuple[Any, Any]]:
        """A fresh PyBullet client (``DIRECT``, no GUI) and the ``pybullet`` module, disconnected on exit."""
        with _quiet_stdout():  # PyBullet prints its argv on every connection
            import pybullet
            from pybullet_utils import bullet_client

            client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        try:
            yield client, pybullet
        finally:
            client.disconnect()

    def execute(self, grasp: WorldGrasp, perturbation: Perturbation) -> TrialResult:
        """One trial of ``grasp`` under ``perturbation``, in a fresh client (settled again, deterministically)."""
        with self._client() as (client, pybullet):
            return _Trial(client, pybullet, self, grasp, perturbation).run()

    def close(self) -> None:
        """Delete the object's mesh files (no trial can run afterwards)."""
        super().close()
        self._folder.cleanup()

    def material_dict(self) -> dict[str, Any]:
        """The object's material with its sources; under the ``uniform`` friction model the frictions are the
        table's ``PhysicsConfig.friction`` (sliding, spinning; no rolling friction), as this engine sets them."""
        payload = super().material_dict()
        if self.config.settings.friction_model != "object":
            sliding, spinning = self.config.physics.friction[:2]
            source = f"SimConfig.physics.friction ({self.config.world} world, uniform friction model)"
            payload |= {"friction": sliding, "spinning_friction": spinning, "rolling_friction": 0.0}
            payload["sources"] = {**payload["sources"], **dict.fromkeys(_FRICTION_SOURCES, source)}
        return payload


class _Trial:
    """One PyBullet trial: build, settle, grasp, measure."""

    def __init__(self, client, pb, owner: PyBulletGraspSimulator, world: WorldGrasp | None, perturbation: Perturbation):
        self.c, self.pb, self.owner, self.world, self.perturbation = client, pb, owner, world, perturbation
        self.config = owner.config
        self.c.setTimeStep(TIMESTEP)
        self.c.setGravity(0, 0, self.config.physics.gravity)
        self.c.setPhysicsEngineParameter(numSolverIterations=100)
        plane = self.c.createCollisionShape(pb.GEOM_PLANE)
        self.table = self.c.createMultiBody(0, plane)
        self.object_friction = self.config.settings.friction_model == "object"
        table_friction = 1.0 if self.object_friction else self.config.physics.friction[0]
        self.c.changeDynamics(self.table, -1, lateralFriction=table_friction)
        if self.object_friction:
            self.c.changeDynamics(self.table, -1, spinningFriction=1.0, rollingFriction=1.0)
        self.body = self._add_object()
        self.gripper = self._add_gripper()

    # -- building ---------------------------------------------------------------------------------------

    def _add_object(self) -> int:
        obj, pb = self.owner.object, self.pb
        props = obj.mass_properties()
        shape = self.c.createCollisionShapeArray(
            [pb.GEOM_MESH] * len(self.owner._meshes),
            fileNames=self.owner._meshes,
            meshScales=[[1.0, 1.0, 1.0]] * len(self.owner._meshes),
        )
        eigenvalues, eigenvectors = np.linalg.eigh(props.inertia)
        if np.linalg.det(eigenvectors) < 0:
            eigenvectors[:, 0] *= -1
        w, x, y, z = matrix_to_quaternion(eigenvectors)
        start, (qw, qx, qy, qz) = drop_pose(
            obj.vertices, props.com, self.config.scene.drop_height, self.config.drop_pose
        )
        scale = self.perturbation.mass_scale
        self.inertial_frame = (props.com.tolist(), [x, y, z, w])
        body = self.c.createMultiBody(
            props.mass * scale,
            shape,
            basePosition=start.tolist(),
            baseOrientation=[qx, qy, qz, qw],
            baseInertialFramePosition=props.com.tolist(),
            baseInertialFrameOrientation=[x, y, z, w],
        )
        sliding, spinning, rolling = (
            obj.material.friction_triple() if self.object_friction else (*self.config.physics.friction[:2], 0.0)
        )
        self.c.changeDynamics(
            body,
            -1,
            lateralFriction=sliding * self.perturbation.friction_scale,
            localInertiaDiagonal=(eigenvalues * scale).tolist(),
            spinningFriction=spinning,
            rollingFriction=rolling,
        )
        return body

    def _add_gripper(self) -> int:
        g, pb, c = self.config.gripper, self.pb, self.c
        pad_t, pad_w, pad_h = g.pad_size
        palm_z = g.finger_length + g.palm_size[2] / 2
        palm = c.createCollisionShape(
            pb.GEOM_BOX, halfExtents=[s / 2 for s in g.palm_size], collisionFramePosition=[0, 0, palm_z]
        )
        pad = c.createCollisionShape(pb.GEOM_BOX, halfExtents=[pad_t / 2, pad_w / 2, pad_h / 2])
        light = 1e-3
        body = c.createMultiBody(
            baseMass=0,
            basePosition=[0, 0, 0],
            linkMasses=[light, light, light, g.palm_mass, g.finger_mass, g.finger_mass],
            linkCollisionShapeIndices=[-1, -1, -1, palm, pad, pad],
            linkVisualShapeIndices=[-1] * 6,
            linkPositions=[
                [0, 0, 0],
                [0, 0, 0],
                [0, 0, 0],
                [0, 0, 0],
                [pad_t / 2, 0, pad_h / 2],
                [-pad_t / 2, 0, pad_h / 2],
            ],
            linkOrientations=[[0, 0, 0, 1]] * 6,
            linkInertialFramePositions=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, palm_z], [0, 0, 0], [0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 6,
            linkParentIndices=[0, 1, 2, 3, 4, 4],
            linkJointTypes=[
                pb.JOINT_PRISMATIC,
                pb.JOINT_PRISMATIC,
                pb.JOINT_PRISMATIC,
                pb.JOINT_REVOLUTE,
                pb.JOINT_PRISMATIC,
                pb.JOINT_PRISMATIC,
            ],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [1, 0, 0], [-1, 0, 0]],
        )
        # The yaw link's frame is the fingertip centre (as in MuJoCo); the palm box sits at the palm's height.
        lateral, spinning = (1.0, 1.0) if self.object_friction else g.pad_friction[:2]
        for link in (_LEFT, _RIGHT):
            c.changeDynamics(body, link, lateralFriction=lateral, spinningFriction=spinning)
        c.setCollisionFilterPair(body, body, _LEFT, _RIGHT, 0)
        return body

    # -- running ----------------------------------------------------------------------------------------

    def _hold(self, pose: list[float], opening: float) -> None:
        g, c, pb = self.config.gripper, self.c, self.pb
        forces = [g.palm_force_limit] * 3 + [YAW_FORCE_LIMIT]
        for joint, target, force in zip((_X, _Y, _Z, _YAW), pose, forces, strict=True):
            c.setJointMotorControl2(self.gripper, joint, pb.POSITION_CONTROL, targetPosition=target, force=force)
        for joint in (_LEFT, _RIGHT):
            c.setJointMotorControl2(
                self.gripper,
                joint,
                pb.POSITION_CONTROL,
                targetPosition=opening / 2,
                force=g.grip_force,
                maxVelocity=g.closing_speed / 2,
            )

    def _steps(self, seconds: float) -> None:
        for _ in range(max(1, round(seconds / TIMESTEP))):
            self.c.stepSimulation()
            self._track()

    def _track(self) -> None:
        if not self.touched and self.c.getContactPoints(self.gripper, self.body):
            self.touched = True
        z = self.c.getBasePositionAndOrientation(self.body)[0][2]
        self.max_z = max(self.max_z, z)

    def settle(self) -> SettleReport:
        """Park the gripper and step until the object is at rest (or ``settle_max_time`` has passed)."""
        g = self.config.gripper
        park = [0.0, 0.0, PARK_HEIGHT, 0.0]
        for joint, value in zip((_X, _Y, _Z, _YAW), park, strict=True):
            self.c.resetJointState(self.gripper, joint, value)
        self._hold(park, g.max_opening)
        time_s = math.inf  # not at rest
        for step in range(1, round(self.config.scene.settle_max_time / TIMESTEP) + 1):
            self.c.stepSimulation()
            v, w = self.c.getBaseVelocity(self.body)
            if np.linalg.norm(v) + np.linalg.norm(w) * SETTLE_RADIUS < self.config.scene.settle_speed:
                time_s = step * TIMESTEP
                break
        position, orientation = self.c.getBasePositionAndOrientation(self.body)
        return SettleReport(time_s, tuple(position), tuple(_quat_xyzw_to_wxyz(orientation)))

    def object_points(self) -> np.ndarray:
        """Every vertex of the object's convex pieces in the world frame, (n, 3) metres."""
        position, orientation = self.c.getBasePositionAndOrientation(self.body)  # of the inertial frame
        world_from_inertial = self._pose_matrix(position, orientation)
        inertial_from_body = np.linalg.inv(self._pose_matrix(*self.inertial_frame))
        local = np.concatenate([hull.vertices for hull in self.owner.object.hulls])
        points = np.c_[local, np.ones(len(local))] @ (world_from_inertial @ inertial_from_body).T
        return points[:, :3]

    def _pose_matrix(self, position: Sequence[float], orientation_xyzw: Sequence[float]) -> np.ndarray:
        """The 4×4 transform of a PyBullet position and (x, y, z, w) quaternion."""
        pose = np.eye(4)
        pose[:3, :3] = np.reshape(self.c.getMatrixFromQuaternion(orientation_xyzw), (3, 3))
        pose[:3, 3] = position
        return pose

    def check_on_table(self) -> None:
        """Raise unless the settled object came to rest, above the table, wholly in the camera's view."""
        name = self.owner.object.name
        if not math.isfinite(self.owner.settle.time_s):
            raise SimulationError(
                f"object {name!r} did not come to rest within {self.config.scene.settle_max_time} s in PyBullet"
            )
        points = self.object_points()
        if points[:, 2].mean() < 0.0:
            raise SimulationError(f"object {name!r} fell through the table while settling in PyBullet")
        camera = camera_model(self.config.camera)
        half_view = camera.position[2] * np.array([camera.cx / camera.fx, camera.cy / camera.fy])
        if (np.abs(points[:, :2]) > half_view).any():
            raise SimulationError(f"object {name!r} rolled out of the overhead camera's view while settling")

    def overhead(self, camera: CameraModel) -> OverheadImage:
        """The overhead view by one ray per pixel centre (depth along the optical axis, metres; the object's mask;
        RGB shaded by height as MuJoCo's GL-free fallback shades it)."""
        rays = pixel_rays(camera)
        origin = np.asarray(camera.position, dtype=float)
        ends = origin + rays * FAR
        hits = []
        for first in range(0, len(rays), RAY_BATCH):
            stop = first + RAY_BATCH
            starts = np.broadcast_to(origin, (len(ends[first:stop]), 3))
            hits += self.c.rayTestBatch(starts.tolist(), ends[first:stop].tolist(), numThreads=0)
        body = np.array([hit[0] for hit in hits]).reshape(camera.height, camera.width)
        fraction = np.array([hit[2] for hit in hits]).reshape(camera.height, camera.width)
        depth = np.where(body >= 0, fraction * FAR, FAR).astype(np.float32)  # rays scaled to z = -1
        mask = body == self.body
        colours = np.where(mask[..., None], OBJECT_RGB, TABLE_RGB)
        height = np.clip((camera.position[2] - depth) / 0.15, 0.0, 1.0)[..., None]
        rgb = (255 * colours * (0.7 + 0.3 * height)).clip(0, 255).astype(np.uint8)
        return OverheadImage(rgb, depth, mask, camera, "pybullet-raycast")

    def _move_object(self) -> None:
        """Shift the settled object along the table and turn it about world z (about its own position)."""
        p = self.perturbation
        pos, orn = self.c.getBasePositionAndOrientation(self.body)
        half = math.radians(p.object_dyaw_deg) / 2.0
        _, turned = self.c.multiplyTransforms([0, 0, 0], [0, 0, math.sin(half), math.cos(half)], [0, 0, 0], orn)
        self.c.resetBasePositionAndOrientation(self.body, [pos[0] + p.object_dx, pos[1] + p.object_dy, pos[2]], turned)

    def run(self) -> TrialResult:
        world, p, trial = self.world, self.perturbation, self.config.trial
        self.settle()
        if p.moves_object:
            self._move_object()
        start_pos, start_orn = self.c.getBasePositionAndOrientation(self.body)
        self.touched, self.max_z = False, start_pos[2]
        x, y, yaw = p.executed(world)
        for joint, value in zip((_X, _Y, _Z, _YAW), (x, y, world.approach_height, yaw), strict=True):
            self.c.resetJointState(self.gripper, joint, value)
        for joint in (_LEFT, _RIGHT):
            self.c.resetJointState(self.gripper, joint, world.opening / 2)
        descent = world.approach_height - world.position[2]
        steps = max(1, math.ceil(descent / (trial.descend_speed * TIMESTEP)))
        for k in range(1, steps + 1):
            self._hold([x, y, world.approach_height - descent * k / steps, yaw], world.opening)
            self.c.stepSimulation()
            self._track()
        self._steps(PHASES.dwell)
        self._hold([x, y, world.position[2], yaw], 0.0)
        self._steps(world.opening / self.config.gripper.closing_speed + PHASES.fixed_close_margin)
        lift_steps = max(1, math.ceil(trial.lift_height / (trial.lift_speed * TIMESTEP)))
        for k in range(1, lift_steps + 1):
            self._hold([x, y, world.position[2] + trial.lift_height * k / lift_steps, yaw], 0.0)
            self.c.stepSimulation()
            self._track()
        lost_in = self._lost_unless_held(LIFT, start_pos)
        self._steps(trial.hold_time)
        lost_in = lost_in or self._lost_unless_held(HOLD, start_pos)
        transport, shake = self.config.settings.transport, self.config.settings.shake
        if transport is not None and lost_in is None:  # an object already lost is not carried
            lifted = np.array([x, y, world.position[2] + trial.lift_height])
            for offset in transport.offsets(TIMESTEP):
                self._hold([*(lifted + offset), yaw], 0.0)
                self.c.stepSimulation()
                self._track()
            lost_in = self._lost_unless_held(TRANSPORT, start_pos)
        if shake is not None and lost_in is None:
            self._shake(shake, yaw, start_pos[2])
            lost_in = self._lost_unless_held(SHAKE, start_pos)
        return self._measure(start_pos, start_orn, lost_in)

    def _shake(self, shake: ShakeConfig, yaw: float, start_z: float) -> None:
        """Tug the object's centre of mass with each of the shake's forces in turn (PyBullet clears an external
        force after every step, so it is applied at each), the arm holding still, until the object falls out of
        the hand (no longer :func:`~grasprefine.sim.trial.risen` above ``start_z``, where it rested, metres)."""
        mass = self.c.getDynamicsInfo(self.body, -1)[0]
        in_hand = True
        for force in shake.tugs(yaw, mass * abs(self.config.physics.gravity)):
            for _ in range(max(1, round(shake.tug_time / TIMESTEP))):
                position = self.c.getBasePositionAndOrientation(self.body)[0]  # the inertial frame: the centre of mass
                self.c.applyExternalForce(self.body, -1, force.tolist(), position, self.pb.WORLD_FRAME)
                self.c.stepSimulation()
                self._track()
                in_hand = risen(position[2] - start_z, self.config.trial)
                if not in_hand:  # fallen out of the hand: nothing shakes it any more
                    break
            if not in_hand:
                break
        self._steps(shake.settle_time)

    def _holding_now(self) -> tuple[float, bool, bool]:
        """The jaw opening (metres) and whether the object touches the left and the right pad."""
        opening = sum(self.c.getJointState(self.gripper, j)[0] for j in (_LEFT, _RIGHT))
        left, right = (bool(self.c.getContactPoints(self.gripper, self.body, linkIndexA=j)) for j in (_LEFT, _RIGHT))
        return float(opening), left, right

    def _lost_unless_held(self, phase: str, start_pos: Sequence[float]) -> str | None:
        """``phase`` if the gripper does not hold the object up now (:func:`~grasprefine.sim.trial.holding`)."""
        opening, left, right = self._holding_now()
        lift = self.c.getBasePositionAndOrientation(self.body)[0][2] - start_pos[2]
        return None if holding(lift, left, right, opening, self.config.trial) else phase

    def _measure(self, start_pos, start_orn, lost_in: str | None) -> TrialResult:
        pos, orn = self.c.getBasePositionAndOrientation(self.body)
        velocity, spin = self.c.getBaseVelocity(self.body)
        joints = self.c.getJointStates(self.gripper, list(range(_RIGHT + 1)))
        opening, left, right = self._holding_now()
        state = [*pos, *orn, *velocity, *spin, *(value for joint in joints for value in joint[:2])]
        finite = bool(np.isfinite(state).all())
        sim_error = simulation_error(finite, np.array(pos), np.array(velocity), np.array(start_pos), self.config.trial)
        measured = Measurement(
            lift=float(pos[2] - start_pos[2]),
            max_lift=float(self.max_z - start_pos[2]),
            rotation=quat_geodesic_angle(_quat_xyzw_to_wxyz(start_orn), _quat_xyzw_to_wxyz(orn)),
            opening=opening,
            touched=self.touched,
            held_left=left,
            held_right=right,
            lost_in=lost_in,
        )
        return judge(measured, sim_error, self.perturbation, self.config.trial)
