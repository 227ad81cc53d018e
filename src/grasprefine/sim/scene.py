"""Building the MuJoCo scene: table, object, overhead camera and the RG2-like floating gripper.

Model building only; stepping lives in :mod:`grasprefine.sim.grasp` and settling in
:mod:`grasprefine.sim.simulator`. Names are resolved to ids once, in :class:`SceneIds`.

The gripper's body frame is at the fingertip centre: its x/y/z slide joints give the fingertips' position
and its yaw hinge the closing-axis direction (the closing axis is the gripper's local x). Each finger slides
along that axis; a fixed tendon sums the two finger joints into the *opening* (distance between the pads'
inner faces), a joint equality keeps the fingers symmetric, and a force-limited position actuator on the
tendon closes them with ``grip_force`` newtons per finger.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasprefine.objects.model import ObjectModel
from grasprefine.robots.ur5 import ALPHA, JOINT_LIMITS, A, D, matrix_to_quaternion
from grasprefine.sim._mujoco import mujoco
from grasprefine.sim.config import SimConfig

SIDE_CAMERA = (0.6, 0.12, 0.25)
"""Position of the video camera, metres."""
SIDE_TARGET = np.array([0.0, 0.0, 0.1])
ARM_AND_HAND = 3
"""Collision bits of the table and object: they collide with the gripper (bit 1) and with arm links (bit 2),
which collide with nothing else."""
GRIPPER_GROUP = 3
"""Geom group of the gripper, hidden from the overhead camera."""
PARK_HEIGHT = 0.45
"""Fingertip height of the idle gripper during settling and imaging, metres (hidden from the camera)."""
TABLE_RGBA = (0.45, 0.43, 0.4, 1.0)

UR5_A, UR5_D, UR5_ALPHA, UR5_JOINT_LIMITS = A, D, ALPHA, JOINT_LIMITS
UR5_MASSES = (3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)
"""Link masses of the UR5, kilograms (from its published description)."""
UR5_RADII = (0.06, 0.055, 0.045, 0.04, 0.04, 0.035)
"""Capsule radii of the simplified links, metres."""
UR5_TORQUE = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
"""Joint torque limits, N·m (UR5 data sheet: 150 N·m for the three large joints, 28 for the wrists)."""
UR5_GAIN = 2000.0
"""Stiffness of the joint servos, N·m/rad."""
UR5_JOINT_INERTIA = (1.0, 1.5, 0.4, 0.1, 0.1, 0.1)
"""Rough inertia seen by each joint, kg·m², for critically damped servos."""

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_SOLVERS = {
    "newton": mujoco.mjtSolver.mjSOL_NEWTON,
    "cg": mujoco.mjtSolver.mjSOL_CG,
    "pgs": mujoco.mjtSolver.mjSOL_PGS,
}
_CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}


@dataclass(frozen=True)
class SceneIds:
    """Ids of the scene's named elements, resolved once after compiling.

    Attributes:
        object_body: the object's body id.
        object_qpos: slice of the object's free joint in qpos (3 position + 4 quaternion).
        object_qvel: slice of the object's free joint in qvel (3 linear + 3 angular).
        object_geoms: ids of the object's collision geoms.
        gripper_geoms: ids of every geom of the robot (gripper, and the arm's links with the UR5).
        pad_geoms: ids of the left and right pads.
        pose_qpos: qpos addresses of the joints that place the gripper: x, y, z, yaw (floating) or the UR5's six.
        pose_qvel: qvel addresses of the same joints.
        finger_qpos: qpos addresses of the left and right finger joints.
        finger_qvel: qvel addresses of the left and right finger joints.
        pose_actuators: the servos of the pose joints (the first actuators, in joint order).
        opening_actuator: the opening servo (the last actuator).
        overhead_camera: the overhead camera id.
        side_camera: the side-view camera id (videos).
    """

    object_body: int
    object_qpos: slice
    object_qvel: slice
    object_geoms: np.ndarray
    gripper_geoms: np.ndarray
    pad_geoms: tuple[int, int]
    pose_qpos: np.ndarray
    pose_qvel: np.ndarray
    finger_qpos: np.ndarray
    finger_qvel: np.ndarray
    pose_actuators: slice
    opening_actuator: int
    overhead_camera: int
    side_camera: int


def build_model(obj: ObjectModel, config: SimConfig) -> tuple[mujoco.MjModel, SceneIds]:
    """Compile the scene for ``obj``; the object starts ``drop_height`` above the table, centred."""
    spec = mujoco.MjSpec()
    spec.modelname = "grasprefine"
    _set_options(spec, config)
    _add_table_and_lights(spec, config)
    _add_cameras(spec, config)
    _add_object(spec, obj, config)
    (_add_ur5_gripper if config.robot == "ur5" else _add_floating_gripper)(spec, config)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ValueError(f"MuJoCo could not compile the scene of {obj.name!r}: {exc}") from exc
    return model, _resolve_ids(model, config.robot)


def _set_options(spec: mujoco.MjSpec, config: SimConfig) -> None:
    physics = config.physics
    spec.option.timestep = physics.timestep
    spec.option.integrator = _INTEGRATORS[physics.integrator]
    spec.option.solver = _SOLVERS[physics.solver]
    spec.option.cone = _CONES[physics.cone]
    spec.option.impratio = physics.impratio
    spec.option.iterations = physics.iterations
    spec.option.gravity = [0.0, 0.0, physics.gravity]
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]


def _contact(geom: mujoco.MjsGeom, config: SimConfig, friction: tuple[float, float, float]) -> None:
    geom.friction = list(friction)
    geom.solref = list(config.physics.solref)
    geom.solimp = [*config.physics.solimp, 0.5, 2.0]  # + MuJoCo's default midpoint and power
    geom.condim = 4


def _add_table_and_lights(spec: mujoco.MjSpec, config: SimConfig) -> None:
    table = spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[*config.scene.table_size, 0.05],
        rgba=list(TABLE_RGBA),
    )
    _contact(table, config, config.physics.friction)
    table.condim = 3
    table.conaffinity = ARM_AND_HAND
    spec.worldbody.add_light(
        name="overhead",
        pos=[0.3, -0.3, 1.2],
        dir=[-0.25, 0.25, -1.0],
        castshadow=False,
        diffuse=[0.45, 0.45, 0.45],
        specular=[0.05, 0.05, 0.05],
    )


def _add_cameras(spec: mujoco.MjSpec, config: SimConfig) -> None:
    camera = config.camera
    spec.worldbody.add_camera(name="overhead", pos=[0.0, 0.0, camera.height_m], quat=[1, 0, 0, 0], fovy=camera.fovy_deg)
    # Side view for videos: 0.6 m out along +x (clear of the UR5, which stands on −y), looking at the grasp
    # area 0.1 m above the table.
    spec.worldbody.add_camera(
        name="side", pos=list(SIDE_CAMERA), quat=_look_at(np.array(SIDE_CAMERA), SIDE_TARGET), fovy=45.0
    )


def _look_at(position: np.ndarray, target: np.ndarray) -> list[float]:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``position`` looking at ``target`` with world z up."""
    backward = (position - target) / np.linalg.norm(position - target)  # the camera looks along its −z
    right = np.cross([0.0, 0.0, 1.0], backward)
    right /= np.linalg.norm(right)
    up = np.cross(backward, right)
    return matrix_to_quaternion(np.column_stack([right, up, backward])).tolist()


def _add_object(spec: mujoco.MjSpec, obj: ObjectModel, config: SimConfig) -> None:
    vertices = obj.vertices
    lowest = vertices[:, 2].min()
    centre = (vertices[:, :2].max(axis=0) + vertices[:, :2].min(axis=0)) / 2.0
    body = spec.worldbody.add_body(name="object", pos=[-centre[0], -centre[1], config.scene.drop_height - lowest])
    body.add_freejoint(name="object_free")
    props = obj.mass_properties()
    body.explicitinertial = True
    body.mass = props.mass
    body.ipos = props.com.tolist()
    inertia = props.inertia
    body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    for index, piece in enumerate(obj.pieces):
        mesh = spec.add_mesh(name=f"object_piece_{index}", uservert=piece.ravel().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = body.add_geom(
            name=f"object_geom_{index}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            rgba=list(obj.rgba),
        )
        _contact(geom, config, config.physics.friction)
        geom.conaffinity = ARM_AND_HAND


def _add_floating_gripper(spec: mujoco.MjSpec, config: SimConfig) -> None:
    """The gripper on x, y, z slides and a yaw hinge with position servos."""
    palm = spec.worldbody.add_body(name="gripper", pos=[0, 0, 0], gravcomp=1.0)
    for axis_name, axis in (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("z", [0, 0, 1])):
        palm.add_joint(name=f"gripper_{axis_name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    palm.add_joint(name="gripper_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=0.01)
    _add_hand(spec, palm, config)
    g = config.gripper
    moving_mass = g.palm_mass + 2 * g.finger_mass
    kv = 2.0 * np.sqrt(g.position_gain * moving_mass)  # critically damped
    for axis in "xyz":
        _position_actuator(
            spec, f"servo_{axis}", mujoco.mjtTrn.mjTRN_JOINT, f"gripper_{axis}", g.position_gain, kv, g.palm_force_limit
        )
    yaw_kv = 2.0 * np.sqrt(g.yaw_gain * 0.012)
    _position_actuator(spec, "servo_yaw", mujoco.mjtTrn.mjTRN_JOINT, "gripper_yaw", g.yaw_gain, yaw_kv, 20.0)
    _add_opening_actuator(spec, config)


def _add_ur5_gripper(spec: mujoco.MjSpec, config: SimConfig) -> None:
    """A UR5 built from its DH table (capsule links, position-servoed joints), the gripper at its flange.

    Body i carries joint i about its z axis; body i+1 sits at ``Tz(d_i) Tx(a_i) Rx(α_i)`` in body i, so the
    flange is exactly the DH forward kinematics. Links collide with the table and the object, not with each
    other or the gripper. Gravity is compensated, as by the arm's own controller.
    """
    mount = config.ur5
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
        contype=2,
        conaffinity=0,
        rgba=[0.4, 0.45, 0.5, 1],
    )
    for i in range(6):
        body = parent.add_body(name=f"ur5_link{i + 1}", gravcomp=1.0)
        if i > 0:
            body.pos = [UR5_A[i - 1], 0.0, UR5_D[i - 1]]
            body.quat = [np.cos(UR5_ALPHA[i - 1] / 2), np.sin(UR5_ALPHA[i - 1] / 2), 0, 0]
        body.add_joint(
            name=f"ur5_joint{i + 1}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            armature=0.1,
            damping=5.0,
            range=np.degrees(UR5_JOINT_LIMITS[i]).tolist(),  # MjSpec takes hinge ranges in degrees
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, UR5_A[i], 0, UR5_D[i]],
            size=[UR5_RADII[i], 0, 0],
            mass=UR5_MASSES[i],
            group=GRIPPER_GROUP,
            contype=2,
            conaffinity=0,
            rgba=[0.55, 0.6, 0.65, 1],
        )
        parent = body
    hand = parent.add_body(
        name="gripper", pos=[UR5_A[5], 0.0, UR5_D[5] + mount.tcp_offset], quat=[0, 1, 0, 0], gravcomp=1.0
    )
    _add_hand(spec, hand, config)
    for i in range(6):
        kv = 2.0 * np.sqrt(UR5_GAIN * UR5_JOINT_INERTIA[i])
        _position_actuator(
            spec, f"servo_ur5_{i + 1}", mujoco.mjtTrn.mjTRN_JOINT, f"ur5_joint{i + 1}", UR5_GAIN, kv, UR5_TORQUE[i]
        )
    _add_opening_actuator(spec, config)


def _add_hand(spec: mujoco.MjSpec, palm: mujoco.MjsBody, config: SimConfig) -> None:
    """Palm, two tendon-coupled fingers with pads, under ``palm`` (its frame: the fingertip centre, z up)."""
    g = config.gripper
    pad_t, pad_w, pad_h = g.pad_size
    half_open = g.max_opening / 2.0
    palm_x, palm_y, palm_z = g.palm_size
    palm.add_geom(
        name="palm",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[palm_x / 2, palm_y / 2, palm_z / 2],
        pos=[0, 0, g.finger_length + palm_z / 2],
        mass=g.palm_mass,
        group=GRIPPER_GROUP,
        rgba=[0.3, 0.3, 0.32, 1],
    )
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = palm.add_body(name=f"finger_{side}", pos=[sign * pad_t / 2, 0, 0], gravcomp=1.0)
        finger.add_joint(
            name=f"finger_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[sign, 0, 0],
            range=[0.0, half_open],
            damping=g.finger_damping,
        )
        link_h = g.finger_length - pad_h
        finger.add_geom(
            name=f"link_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[pad_t / 2, pad_w / 2 * 0.8, link_h / 2],
            pos=[sign * pad_t / 2, 0, pad_h + link_h / 2],
            mass=g.finger_mass / 3,
            group=GRIPPER_GROUP,
            rgba=[0.75, 0.75, 0.78, 1],
        )
        pad = finger.add_geom(
            name=f"pad_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[pad_t / 2, pad_w / 2, pad_h / 2],
            pos=[0, 0, pad_h / 2],
            mass=2 * g.finger_mass / 3,
            group=GRIPPER_GROUP,
            rgba=[0.15, 0.15, 0.15, 1],
        )
        _contact(pad, config, g.pad_friction)
    spec.add_exclude(bodyname1="finger_left", bodyname2="finger_right")
    spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="finger_left", name2="finger_right", solref=[0.005, 1.0])
    opening = spec.add_tendon(name="opening")
    opening.wrap_joint("finger_left", 1.0)
    opening.wrap_joint("finger_right", 1.0)


def _position_actuator(
    spec: mujoco.MjSpec, name: str, trntype: int, target: str, kp: float, kv: float, force: float
) -> None:
    actuator = spec.add_actuator(name=name, trntype=trntype, target=target)
    actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    actuator.gainprm[0] = kp
    actuator.biasprm[1] = -kp
    actuator.biasprm[2] = -kv
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = [-force, force]


def _add_opening_actuator(spec: mujoco.MjSpec, config: SimConfig) -> None:
    """The opening servo (the last actuator); it saturates at grip_force once the pads are 5 mm from target."""
    g = config.gripper
    _position_actuator(
        spec, "servo_opening", mujoco.mjtTrn.mjTRN_TENDON, "opening", g.grip_force / 0.005, 0.0, g.grip_force
    )


def _resolve_ids(model: mujoco.MjModel, robot: str) -> SceneIds:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    body = bid("object")
    free = jid("object_free")
    qadr, vadr = model.jnt_qposadr[free], model.jnt_dofadr[free]
    robot_bodies = {bid(n) for n in ("gripper", "finger_left", "finger_right")}
    if robot == "ur5":
        robot_bodies |= {bid("ur5_base")} | {bid(f"ur5_link{i}") for i in range(1, 7)}
        joints = [jid(f"ur5_joint{i}") for i in range(1, 7)]
    else:
        joints = [jid(f"gripper_{a}") for a in ("x", "y", "z", "yaw")]
    geom_body = model.geom_bodyid
    fingers = [jid("finger_left"), jid("finger_right")]
    return SceneIds(
        object_body=body,
        object_qpos=slice(int(qadr), int(qadr) + 7),
        object_qvel=slice(int(vadr), int(vadr) + 6),
        object_geoms=np.flatnonzero(geom_body == body),
        gripper_geoms=np.flatnonzero(np.isin(geom_body, list(robot_bodies))),
        pad_geoms=(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad_left"),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad_right"),
        ),
        pose_qpos=model.jnt_qposadr[joints].copy(),
        pose_qvel=model.jnt_dofadr[joints].copy(),
        finger_qpos=model.jnt_qposadr[fingers].copy(),
        finger_qvel=model.jnt_dofadr[fingers].copy(),
        pose_actuators=slice(0, len(joints)),
        opening_actuator=len(joints),
        overhead_camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overhead"),
        side_camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "side"),
    )
