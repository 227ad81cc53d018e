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
from grasprefine.sim._mujoco import mujoco
from grasprefine.sim.config import SimConfig

GRIPPER_GROUP = 3
"""Geom group of the gripper, hidden from the overhead camera."""
PARK_HEIGHT = 0.45
"""Fingertip height of the idle gripper during settling and imaging, metres (hidden from the camera)."""
TABLE_RGBA = (0.45, 0.43, 0.4, 1.0)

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
        gripper_geoms: ids of every gripper geom.
        pad_geoms: ids of the left and right pads.
        gripper_qpos: qpos addresses of the x, y, z and yaw joints.
        gripper_qvel: qvel addresses of the x, y, z and yaw joints.
        finger_qpos: qpos addresses of the left and right finger joints.
        finger_qvel: qvel addresses of the left and right finger joints.
        actuators: actuator ids of x, y, z, yaw and the opening.
        overhead_camera: the overhead camera id.
        side_camera: the side-view camera id (videos).
    """

    object_body: int
    object_qpos: slice
    object_qvel: slice
    object_geoms: np.ndarray
    gripper_geoms: np.ndarray
    pad_geoms: tuple[int, int]
    gripper_qpos: np.ndarray
    gripper_qvel: np.ndarray
    finger_qpos: np.ndarray
    finger_qvel: np.ndarray
    actuators: np.ndarray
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
    _add_gripper(spec, config)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ValueError(f"MuJoCo could not compile the scene of {obj.name!r}: {exc}") from exc
    return model, _resolve_ids(model)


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
    # Side view for videos: 0.55 m out along -y, looking at the grasp area 0.1 m above the table.
    pitch = np.arctan2(0.55, 0.12)
    spec.worldbody.add_camera(
        name="side", pos=[0.0, -0.55, 0.22], quat=[np.cos(pitch / 2), np.sin(pitch / 2), 0, 0], fovy=45.0
    )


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


def _add_gripper(spec: mujoco.MjSpec, config: SimConfig) -> None:
    g = config.gripper
    pad_t, pad_w, pad_h = g.pad_size
    half_open = g.max_opening / 2.0
    palm = spec.worldbody.add_body(name="gripper", pos=[0, 0, 0], gravcomp=1.0)
    for axis_name, axis in (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("z", [0, 0, 1])):
        palm.add_joint(name=f"gripper_{axis_name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    palm.add_joint(name="gripper_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=0.01)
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
    _add_gripper_actuators(spec, config)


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


def _add_gripper_actuators(spec: mujoco.MjSpec, config: SimConfig) -> None:
    g = config.gripper
    moving_mass = g.palm_mass + 2 * g.finger_mass
    kv = 2.0 * np.sqrt(g.position_gain * moving_mass)  # critically damped
    for axis in "xyz":
        _position_actuator(
            spec,
            f"servo_{axis}",
            mujoco.mjtTrn.mjTRN_JOINT,
            f"gripper_{axis}",
            g.position_gain,
            kv,
            g.palm_force_limit,
        )
    yaw_kv = 2.0 * np.sqrt(g.yaw_gain * 0.012)
    _position_actuator(spec, "servo_yaw", mujoco.mjtTrn.mjTRN_JOINT, "gripper_yaw", g.yaw_gain, yaw_kv, 20.0)
    # The opening servo saturates at grip_force once the pads are 5 mm from their target.
    _position_actuator(
        spec, "servo_opening", mujoco.mjtTrn.mjTRN_TENDON, "opening", g.grip_force / 0.005, 0.0, g.grip_force
    )


def _resolve_ids(model: mujoco.MjModel) -> SceneIds:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    free = jid("object_free")
    qadr, vadr = model.jnt_qposadr[free], model.jnt_dofadr[free]
    gripper_bodies = {
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("gripper", "finger_left", "finger_right")
    }
    geom_body = model.geom_bodyid
    joints = [jid(f"gripper_{a}") for a in ("x", "y", "z", "yaw")]
    fingers = [jid("finger_left"), jid("finger_right")]
    actuators = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"servo_{a}") for a in ("x", "y", "z", "yaw", "opening")
    ]
    return SceneIds(
        object_body=body,
        object_qpos=slice(int(qadr), int(qadr) + 7),
        object_qvel=slice(int(vadr), int(vadr) + 6),
        object_geoms=np.flatnonzero(geom_body == body),
        gripper_geoms=np.flatnonzero(np.isin(geom_body, list(gripper_bodies))),
        pad_geoms=(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad_left"),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad_right"),
        ),
        gripper_qpos=model.jnt_qposadr[joints].copy(),
        gripper_qvel=model.jnt_dofadr[joints].copy(),
        finger_qpos=model.jnt_qposadr[fingers].copy(),
        finger_qvel=model.jnt_dofadr[fingers].copy(),
        actuators=np.array(actuators),
        overhead_camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overhead"),
        side_camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "side"),
    )
