"""Building the MuJoCo scene: table, object, cameras, and the configured robot carrying the RG2-like hand.

Model building only; stepping lives in :mod:`grasprefine.sim.grasp` and settling in
:mod:`grasprefine.sim.simulator`. The robot (``SimConfig.robot``, one of :data:`grasprefine.robots.ROBOTS`)
adds itself and the gripper's hand (:mod:`grasprefine.grippers`). Names are resolved to ids once, in :class:`SceneIds`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasprefine._mujoco import mujoco, route_warnings
from grasprefine.geometry import matrix_to_quaternion
from grasprefine.grippers.base import ARM_AND_HAND, set_contact
from grasprefine.objects.model import ObjectModel
from grasprefine.robots import Robot, get_robot
from grasprefine.sim.config import SimConfig
from grasprefine.sim.trial import drop_pose

SIDE_CAMERA = (0.6, 0.12, 0.25)
"""Position of the video camera, metres."""
SIDE_TARGET = np.array([0.0, 0.0, 0.1])
TABLE_RGBA = (0.45, 0.43, 0.4, 1.0)
TOUCH_SENSOR = "robot_touches_object"
"""The contact sensor counting the contacts between the robot (every body below its root) and the object."""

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
        pad_geoms: ids of the left and right pads.
        pose_qpos: qpos addresses of the joints that place the gripper: x, y, z, yaw (floating) or the UR5's six.
        pose_qvel: qvel addresses of the same joints.
        finger_qpos: qpos addresses of the left and right finger joints.
        finger_qvel: qvel addresses of the left and right finger joints.
        pose_actuators: the servos of the pose joints (the first actuators, in joint order).
        opening_actuator: the opening servo (the last actuator).
        overhead_camera: the overhead camera id.
        side_camera: the side-view camera id (videos).
        touch_sensor: the address in ``sensordata`` of :data:`TOUCH_SENSOR`: after a step, the number of contacts
            between the object and a geom of the robot, any body below its root (the floating gripper's palm, the
            UR5's base); MuJoCo computes it with the step's contacts.
    """

    object_body: int
    object_qpos: slice
    object_qvel: slice
    object_geoms: np.ndarray
    pad_geoms: tuple[int, int]
    pose_qpos: np.ndarray
    pose_qvel: np.ndarray
    finger_qpos: np.ndarray
    finger_qvel: np.ndarray
    pose_actuators: slice
    opening_actuator: int
    overhead_camera: int
    side_camera: int
    touch_sensor: int


def build_model(obj: ObjectModel, config: SimConfig) -> tuple[mujoco.MjModel, SceneIds]:
    """Compile the scene for ``obj``; the object starts ``drop_height`` above the table, centred, in the
    world's drop pose. MuJoCo's warnings go to Python logging from here on (:func:`route_warnings`)."""
    route_warnings()
    spec = mujoco.MjSpec()
    spec.modelname = "grasprefine"
    _set_options(spec, config)
    _add_table_and_lights(spec, config)
    _add_cameras(spec, config)
    _add_object(spec, obj, config)
    robot = get_robot(config.robot)
    robot.add_to_scene(spec, config)
    _add_touch_sensor(spec)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ValueError(f"MuJoCo could not compile the scene of {obj.name!r}: {exc}") from exc
    return model, _resolve_ids(model, robot)


def _set_options(spec: mujoco.MjSpec, config: SimConfig) -> None:
    physics = config.physics
    spec.option.timestep = physics.timestep
    spec.option.integrator = _INTEGRATORS[physics.integrator]
    spec.option.solver = _SOLVERS[physics.solver]
    spec.option.cone = _CONES[physics.cone]
    spec.option.impratio = config.impratio
    spec.option.iterations = physics.iterations
    spec.option.gravity = [0.0, 0.0, physics.gravity]
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]


def _add_table_and_lights(spec: mujoco.MjSpec, config: SimConfig) -> None:
    table = spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[*config.scene.table_size, 0.05],
        rgba=list(TABLE_RGBA),
    )
    set_contact(table, config, config.physics.friction)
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


OBJECT_PRIORITY = 1
"""Contact priority of the object's geoms under the ``object`` friction model (everything else has 0): MuJoCo
then takes a contact's friction, condim, solref and solimp from the object's geom alone."""


def object_friction(obj: ObjectModel, config: SimConfig) -> tuple[float, float, float]:
    """(sliding, torsional, rolling) friction of the object's geoms: the object's material under the ``object``
    friction model, ``PhysicsConfig.friction`` under ``uniform``."""
    if config.settings.friction_model == "object":
        return obj.material.friction_triple()
    return config.physics.friction


def floored_inertia(inertia: np.ndarray, mass: float, min_gyration_radius: float) -> np.ndarray:
    """``inertia`` (3×3, kg·m²) with every principal moment raised to at least ``mass · min_gyration_radius²``.

    The principal axes are kept. Raising moments keeps the triangle inequality that MuJoCo's compiler checks
    (with a ≤ b ≤ c, a' + b' ≥ a + b ≥ c while the floor is below c, and all three equal the floor above it).
    """
    floor = mass * min_gyration_radius**2
    moments, axes = np.linalg.eigh(inertia)
    if moments.min() >= floor:
        return inertia
    moments = np.maximum(moments, floor)
    return (axes * moments) @ axes.T


def _add_object(spec: mujoco.MjSpec, obj: ObjectModel, config: SimConfig) -> None:
    settings = config.settings
    props = obj.mass_properties()
    start, quat = drop_pose(obj.vertices, props.com, config.scene.drop_height, config.drop_pose)
    body = spec.worldbody.add_body(name="object", pos=start.tolist(), quat=quat.tolist())
    body.add_freejoint(name="object_free")
    body.explicitinertial = True
    body.mass = props.mass
    body.ipos = props.com.tolist()
    inertia = props.inertia
    if settings.min_gyration_radius > 0:
        inertia = floored_inertia(inertia, props.mass, settings.min_gyration_radius)
    body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    friction = object_friction(obj, config)
    for index, piece in enumerate(obj.pieces):
        mesh = spec.add_mesh(name=f"object_piece_{index}", uservert=piece.ravel().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = body.add_geom(
            name=f"object_geom_{index}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            rgba=list(obj.rgba),
        )
        set_contact(geom, config, friction)
        geom.conaffinity = ARM_AND_HAND
        if settings.friction_model == "object":
            geom.priority = OBJECT_PRIORITY


def _add_touch_sensor(spec: mujoco.MjSpec) -> None:
    """:data:`TOUCH_SENSOR`: MuJoCo's contact sensor (``found``: the number of matching contacts) between the
    subtree of the robot's root body, the world's child above the hand, and the object's body."""
    root = spec.body("gripper")
    while root.parent.name != spec.worldbody.name:
        root = root.parent
    spec.add_sensor(
        name=TOUCH_SENSOR,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,  # the body's subtree
        objname=root.name,
        reftype=mujoco.mjtObj.mjOBJ_BODY,
        refname="object",
        intprm=[1, 0, 1],  # data "found", no reduction, one slot
    )


def _resolve_ids(model: mujoco.MjModel, robot: Robot) -> SceneIds:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    body = bid("object")
    free = jid("object_free")
    qadr, vadr = model.jnt_qposadr[free], model.jnt_dofadr[free]
    joints = [jid(name) for name in robot.pose_joints]
    geom_body = model.geom_bodyid
    fingers = [jid("finger_left"), jid("finger_right")]
    return SceneIds(
        object_body=body,
        object_qpos=slice(int(qadr), int(qadr) + 7),
        object_qvel=slice(int(vadr), int(vadr) + 6),
        object_geoms=np.flatnonzero(geom_body == body),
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
        touch_sensor=int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, TOUCH_SENSOR)]),
    )
