"""Executing one grasp trial: open, descend, close to force, lift, hold, measure.

Every trial starts from the object's settled state, restored with ``mjSTATE_INTEGRATION`` (which includes the
solver's warm start), so results are bit-identical whatever trials ran before. The gripper is placed at the
approach pose directly; the object is not settled again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from grasprefine.geometry import quat_geodesic_angle
from grasprefine.sim._mujoco import mujoco
from grasprefine.sim.config import RobustnessConfig, SimConfig, TrialConfig
from grasprefine.sim.drivers import FloatingDriver, PoseDriver, Ur5Driver
from grasprefine.sim.scene import SceneIds
from grasprefine.types import Outcome, TrialResult, WorldGrasp

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
TOUCH_CHECK_PERIOD = 4
"""Steps between two checks for gripper-object contact."""

_ROLE_OTHER, _ROLE_OBJECT, _ROLE_PAD_LEFT, _ROLE_PAD_RIGHT, _ROLE_GRIPPER = range(5)


@dataclass(frozen=True)
class Perturbation:
    """What differs between executions of the same grasp.

    Trials perturb only the grasp execution and friction (:meth:`draw`); robustness checks also move the
    object and change its mass (:meth:`draw_robust`).

    Attributes:
        dx: grasp-centre offset along world x, metres.
        dy: grasp-centre offset along world y, metres.
        dyaw_deg: grasp yaw offset, degrees.
        friction_scale: factor on the sliding friction of the pads and the object.
        object_dx: object moved along world x from its resting pose, metres.
        object_dy: object moved along world y, metres.
        object_dyaw_deg: object turned about world z (about its own position), degrees.
        mass_scale: factor on the object's mass and inertia.
    """

    dx: float = 0.0
    dy: float = 0.0
    dyaw_deg: float = 0.0
    friction_scale: float = 1.0
    object_dx: float = 0.0
    object_dy: float = 0.0
    object_dyaw_deg: float = 0.0
    mass_scale: float = 1.0

    @staticmethod
    def draw(config: TrialConfig, seed: int, trial_index: int) -> Perturbation:
        """Perturbation of trial ``trial_index`` for ``seed``: independent of the grasp and of evaluation order."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, trial_index]))
        dx, dy = rng.uniform(-config.position_jitter, config.position_jitter, size=2)
        dyaw = rng.uniform(-config.yaw_jitter_deg, config.yaw_jitter_deg)
        scale = rng.uniform(1.0 - config.friction_jitter, 1.0 + config.friction_jitter)
        return Perturbation(float(dx), float(dy), float(dyaw), float(scale))

    @staticmethod
    def draw_robust(config: RobustnessConfig, seed: int, sample: int) -> Perturbation:
        """Robustness sample ``sample`` for ``seed`` (a stream separate from the trials')."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, sample, 0x0B]))
        dx, dy = rng.uniform(-config.execution_position, config.execution_position, size=2)
        dyaw = rng.uniform(-config.execution_yaw_deg, config.execution_yaw_deg)
        friction = rng.uniform(*config.friction_scale)
        odx, ody = rng.uniform(-config.object_position, config.object_position, size=2)
        oyaw = rng.uniform(-config.object_yaw_deg, config.object_yaw_deg)
        mass = rng.uniform(*config.mass_scale)
        return Perturbation(*(float(v) for v in (dx, dy, dyaw, friction, odx, ody, oyaw, mass)))


StepObserver = Callable[[mujoco.MjData], None]


def driver_for(config: SimConfig) -> PoseDriver:
    """The pose driver of the configured robot."""
    return Ur5Driver(config.ur5) if config.robot == "ur5" else FloatingDriver()


class TrialRunner:
    """Runs grasp trials on one compiled scene, from its settled state.

    Args:
        model: the compiled scene (its friction is changed during a trial and restored after it).
        ids: the scene's resolved ids.
        config: simulator settings.
        settled_state: the object at rest, as saved by ``mj_getState(..., mjSTATE_INTEGRATION)``.
    """

    def __init__(self, model: mujoco.MjModel, ids: SceneIds, config: SimConfig, settled_state: np.ndarray) -> None:
        self.model = model
        self.ids = ids
        self.config = config
        self.data = mujoco.MjData(model)
        self._settled = settled_state.copy()
        mujoco.mj_setState(model, self.data, self._settled, STATE_SPEC)
        mujoco.mj_forward(model, self.data)
        self._settled_pos = self.data.qpos[ids.object_qpos][:3].copy()
        self._settled_quat = self.data.qpos[ids.object_qpos][3:].copy()
        self._friction_geoms = np.concatenate([ids.object_geoms, np.array(ids.pad_geoms)])
        self._base_friction = model.geom_friction[self._friction_geoms, 0].copy()
        self._base_mass = float(model.body_mass[ids.object_body])
        self._base_inertia = model.body_inertia[ids.object_body].copy()
        self._start_pos, self._start_quat = self._settled_pos, self._settled_quat
        roles = np.full(model.ngeom + 1, _ROLE_OTHER, dtype=np.int8)
        roles[ids.gripper_geoms] = _ROLE_GRIPPER
        roles[ids.object_geoms] = _ROLE_OBJECT
        roles[ids.pad_geoms[0]] = _ROLE_PAD_LEFT
        roles[ids.pad_geoms[1]] = _ROLE_PAD_RIGHT
        self._roles = roles
        self._object_z = int(ids.object_qpos.start) + 2
        self._finger_v = [int(v) for v in ids.finger_qvel]
        self._driver = driver_for(config)
        self._dt = model.opt.timestep

    @property
    def settled_position(self) -> np.ndarray:
        """The object's resting position (its body origin), metres."""
        return self._settled_pos.copy()

    def run(self, grasp: WorldGrasp, perturbation: Perturbation, observer: StepObserver | None = None) -> TrialResult:
        """Execute one trial of ``grasp`` under ``perturbation``; ``observer`` is called after every step."""
        unreachable = self._reset(grasp, perturbation)
        try:
            if unreachable is not None:
                return self._unreachable(unreachable, perturbation)
            touched = self._descend(observer)
            touched |= self._close(grasp, observer)
            max_lift, touched_late = self._lift_and_hold(observer)
            return self._measure(touched or touched_late, max_lift, perturbation, self.config.trial)
        finally:
            self.model.geom_friction[self._friction_geoms, 0] = self._base_friction
            self.model.body_mass[self.ids.object_body] = self._base_mass
            self.model.body_inertia[self.ids.object_body] = self._base_inertia

    def _unreachable(self, reason: str, perturbation: Perturbation) -> TrialResult:
        """A trial the robot cannot execute: reported as such (``sim_error``), never a success, score −1."""
        measured = Measurement(0.0, 0.0, 0.0, 0.0, touched=False, held_left=False, held_right=False)
        return judge(measured, reason, perturbation, self.config.trial)

    # -- phases -------------------------------------------------------------------------------------------

    def _reset(self, grasp: WorldGrasp, perturbation: Perturbation) -> str | None:
        """Restore the resting state, apply the perturbation, place the gripper at the approach pose and plan
        the descent and the lift; the reason the robot cannot reach them, if it cannot."""
        model, data, ids = self.model, self.data, self.ids
        mujoco.mj_setState(model, data, self._settled, STATE_SPEC)
        model.geom_friction[self._friction_geoms, 0] = self._base_friction * perturbation.friction_scale
        model.body_mass[ids.object_body] = self._base_mass * perturbation.mass_scale
        model.body_inertia[ids.object_body] = self._base_inertia * perturbation.mass_scale
        self._move_object(perturbation)
        x = grasp.position[0] + perturbation.dx
        y = grasp.position[1] + perturbation.dy
        yaw = grasp.yaw + math.radians(perturbation.dyaw_deg)
        approach = np.array([x, y, grasp.approach_height, yaw])
        at_grasp = np.array([x, y, grasp.position[2], yaw])
        lifted = np.array([x, y, grasp.position[2] + self.config.trial.lift_height, yaw])
        start = self._driver.joints(approach)
        if start is None:
            return f"unreachable by the {self.config.robot} robot: approach pose {np.round(approach, 3).tolist()}"
        trial, dt = self.config.trial, self._dt
        descent_steps = max(1, math.ceil(abs(grasp.approach_height - grasp.position[2]) / (trial.descend_speed * dt)))
        lift_steps = max(1, math.ceil(trial.lift_height / (trial.lift_speed * dt)))
        self._descent = self._driver.path(approach, at_grasp, descent_steps, start)
        self._lift = (
            None if self._descent is None else self._driver.path(at_grasp, lifted, lift_steps, self._descent[-1])
        )
        if self._descent is None or self._lift is None:
            return f"unreachable by the {self.config.robot} robot: grasp or lift pose {np.round(at_grasp, 3).tolist()}"
        data.qpos[ids.pose_qpos] = start
        data.qpos[ids.finger_qpos] = grasp.opening / 2.0
        data.qvel[ids.pose_qvel] = 0.0
        data.qvel[ids.finger_qvel] = 0.0
        data.ctrl[ids.pose_actuators] = start
        data.ctrl[ids.opening_actuator] = grasp.opening
        self._warnings_before = int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        return None

    def _move_object(self, perturbation: Perturbation) -> None:
        """Shift and turn the resting object (a flat move keeps it resting) and record its start pose."""
        qpos = self.data.qpos[self.ids.object_qpos]
        if perturbation.object_dx or perturbation.object_dy or perturbation.object_dyaw_deg:
            half = math.radians(perturbation.object_dyaw_deg) / 2.0
            turn = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
            quat = np.empty(4)
            mujoco.mju_mulQuat(quat, turn, qpos[3:])
            qpos[:3] += (perturbation.object_dx, perturbation.object_dy, 0.0)
            qpos[3:] = quat
            self.data.qpos[self.ids.object_qpos] = qpos
        self._start_pos, self._start_quat = qpos[:3].copy(), qpos[3:].copy()

    def _steps(self, count: int, observer: StepObserver | None) -> bool:
        """Step ``count`` times; True if the gripper touched the object at a checked step."""
        model, data = self.model, self.data
        touched = False
        for k in range(count):
            mujoco.mj_step(model, data)
            if observer is not None:
                observer(data)
            if not touched and k % TOUCH_CHECK_PERIOD == 0:
                touched = _touching(data, self._roles)
        return touched

    def _follow(self, path: np.ndarray, observer: StepObserver | None) -> tuple[bool, float]:
        """Step once per row of ``path``, the pose servos' targets; returns (touched, max object z)."""
        model, data = self.model, self.data
        ctrl, servos, roles, object_z = data.ctrl, self.ids.pose_actuators, self._roles, self._object_z
        touched, max_z = False, -math.inf
        for k, targets in enumerate(path, start=1):
            ctrl[servos] = targets
            mujoco.mj_step(model, data)
            if observer is not None:
                observer(data)
            max_z = max(max_z, data.qpos[object_z])
            if not touched and k % TOUCH_CHECK_PERIOD == 0:
                touched = _touching(data, roles)
        return touched, max_z

    def _descend(self, observer: StepObserver | None) -> bool:
        touched, _ = self._follow(self._descent, observer)
        return self._steps(round(0.05 / self._dt), observer) or touched

    def _close(self, grasp: WorldGrasp, observer: StepObserver | None) -> bool:
        """Command the opening to zero until the fingers stop (on the object or fully closed)."""
        model, data = self.model, self.data
        data.ctrl[self.ids.opening_actuator] = 0.0
        timeout = grasp.opening / self.config.gripper.closing_speed + self.config.trial.close_timeout_margin
        max_steps = math.ceil(timeout / self._dt)
        min_steps = round(0.04 / self._dt)
        left, right = self._finger_v
        still, touched = 0, False
        qvel = data.qvel
        for k in range(max_steps):
            mujoco.mj_step(model, data)
            if observer is not None:
                observer(data)
            if not touched and k % TOUCH_CHECK_PERIOD == 0:
                touched = _touching(data, self._roles)
            still = still + 1 if abs(qvel[left] + qvel[right]) < 0.005 else 0
            if k >= min_steps and still >= 10:
                break
        return self._steps(round(0.05 / self._dt), observer) or touched

    def _lift_and_hold(self, observer: StepObserver | None) -> tuple[float, bool]:
        touched, max_z = self._follow(self._lift, observer)
        hold_steps = round(self.config.trial.hold_time / self._dt)
        for k in range(hold_steps):
            mujoco.mj_step(self.model, self.data)
            if observer is not None:
                observer(self.data)
            if k % TOUCH_CHECK_PERIOD == 0:
                max_z = max(max_z, self.data.qpos[self._object_z])
        max_z = max(max_z, self.data.qpos[self._object_z])
        return float(max_z - self._start_pos[2]), touched

    # -- judging ------------------------------------------------------------------------------------------

    def _measure(self, touched: bool, max_lift: float, perturbation: Perturbation, trial: TrialConfig) -> TrialResult:
        data, ids = self.data, self.ids
        pos = data.qpos[ids.object_qpos][:3]
        quat = data.qpos[ids.object_qpos][3:]
        left, right = _pads_holding(data, self._roles)
        measured = Measurement(
            lift=float(pos[2] - self._start_pos[2]),
            max_lift=max_lift,
            rotation=quat_geodesic_angle(self._start_quat, quat),
            opening=float(data.qpos[ids.finger_qpos].sum()),
            touched=touched,
            held_left=left,
            held_right=right,
        )
        return judge(measured, self._sim_error(), perturbation, trial)

    def _sim_error(self) -> str | None:
        data, ids = self.data, self.ids
        if int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number) > self._warnings_before:
            return "physics diverged (bad acceleration, MuJoCo reset the state)"
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return "physics diverged (non-finite state)"
        speed = float(np.linalg.norm(data.qvel[ids.object_qvel][:3]))
        if speed > self.config.trial.max_object_speed:
            return f"object shot away at {speed:.1f} m/s"
        pos = data.qpos[ids.object_qpos][:3]
        if pos[2] < -0.05 or np.linalg.norm(pos[:2] - self._start_pos[:2]) > 1.0:
            return f"object left the workspace (at {np.round(pos, 3).tolist()} m)"
        return None


@dataclass(frozen=True)
class Measurement:
    """What a trial measured at its end, whatever the physics engine.

    Attributes:
        lift: rise of the object since the grasp began, metres.
        max_lift: largest rise during lift and hold, metres.
        rotation: geodesic angle between the object's orientations at the start and the end, radians.
        opening: final jaw opening, metres.
        touched: whether the gripper touched the object at any checked moment.
        held_left: whether the object touches the left pad at the end.
        held_right: whether the object touches the right pad at the end.
    """

    lift: float
    max_lift: float
    rotation: float
    opening: float
    touched: bool
    held_left: bool
    held_right: bool


def judge(measured: Measurement, sim_error: str | None, perturbation: Perturbation, trial: TrialConfig) -> TrialResult:
    """The trial's success, outcome and score (paper §III-A and eq. 1) from its measurements."""
    valid = sim_error is None
    lift = measured.lift if valid else 0.0
    rotation = measured.rotation if valid else 0.0
    success = (
        valid
        and lift >= trial.success_lift_fraction * trial.lift_height
        and measured.held_left
        and measured.held_right
        and measured.opening >= trial.min_final_opening
    )
    if success:
        stable = math.degrees(rotation) <= trial.stable_rotation_deg
        outcome = Outcome.LIFTED_STABLE if stable else Outcome.LIFTED_ROTATED
        score = 1.0 - rotation / math.pi
    else:
        outcome = Outcome.DROPPED if valid and measured.max_lift >= trial.dropped_lift else Outcome.NO_LIFT
        # A clean miss (never touched) or a sim error scores exactly -1 (paper §III-B).
        score = -1.0 + rotation / math.pi if measured.touched and valid else -1.0
    return TrialResult(
        success=bool(success),
        outcome=outcome,
        rotation_deg=math.degrees(rotation),
        score=float(score),
        lift_m=lift,
        max_lift_m=float(measured.max_lift) if valid else 0.0,
        final_opening_m=measured.opening,
        touched=bool(measured.touched),
        sim_error=sim_error,
        perturbation=asdict(perturbation),
    )


def _touching(data: mujoco.MjData, roles: np.ndarray) -> bool:
    """Whether any contact joins a gripper geom and an object geom."""
    if data.ncon == 0:
        return False
    pair_roles = roles[data.contact.geom[: data.ncon]]
    has_object = (pair_roles == _ROLE_OBJECT).any(axis=1)
    has_gripper = (pair_roles >= _ROLE_PAD_LEFT).any(axis=1)
    return bool((has_object & has_gripper).any())


def _pads_holding(data: mujoco.MjData, roles: np.ndarray) -> tuple[bool, bool]:
    """Whether the object touches the left and the right pad."""
    if data.ncon == 0:
        return False, False
    pair_roles = roles[data.contact.geom[: data.ncon]]
    with_object = (pair_roles == _ROLE_OBJECT).any(axis=1)
    left = bool((with_object & (pair_roles == _ROLE_PAD_LEFT).any(axis=1)).any())
    right = bool((with_object & (pair_roles == _ROLE_PAD_RIGHT).any(axis=1)).any())
    return left, right
