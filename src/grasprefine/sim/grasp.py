"""Executing one grasp trial in MuJoCo: open, descend, close to force, lift, hold, carry (the world's transport
and shake, if any), measure.

The trial's perturbation, fixed phase timings and judgement are engine-neutral (:mod:`grasprefine.sim.trial`);
this is MuJoCo's execution of them, for any robot of :data:`grasprefine.robots.ROBOTS`.

Every trial starts from the object's settled state, restored with ``mjSTATE_INTEGRATION`` (which includes
the solver's warm start), so results are bit-identical whatever trials ran before. The gripper is placed at
the approach pose directly; the object is not settled again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from grasprefine._mujoco import clear_warnings, mujoco, raised_warnings, rollout, warnings_about
from grasprefine.geometry import quat_geodesic_angle
from grasprefine.robots import get_robot
from grasprefine.robots.base import APPROACH, CARRY
from grasprefine.sim.carry import CLOSE, DESCENT, HOLD, LIFT, SHAKE, TRANSPORT, ShakeConfig
from grasprefine.sim.config import SimConfig, TrialConfig
from grasprefine.sim.scene import SceneIds
from grasprefine.sim.trial import (
    NOTHING_MEASURED,
    PHASES,
    Measurement,
    Perturbation,
    holding,
    judge,
    risen,
    simulation_error,
)
from grasprefine.types import TrialResult, WorldGrasp

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
ROLLOUT_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
"""The state ``mujoco.rollout`` starts from and records (time, then qpos, …); the warm start is passed beside it."""
ROLLOUT_INPUTS = mujoco.mjtState.mjSTATE_USER.value
"""The inputs given to ``mujoco.rollout`` for every step: the controls, then the applied forces, equality
activations, mocap poses and user data."""
TOUCH_CHECK_PERIOD = 4
"""Steps between two checks for gripper-object contact."""
STILL_SPEED = 0.005
"""The fingers are still when the opening changes slower than this, m/s."""
STILL_STEPS = 10
"""Closing ends once the fingers have been still for this many steps (after ``PHASES.min_close``)."""

_ROLE_OTHER, _ROLE_OBJECT, _ROLE_PAD_LEFT, _ROLE_PAD_RIGHT = range(4)


StepObserver = Callable[[mujoco.MjData], None]


class TrialRunner:
    """Runs grasp trials on one compiled scene, from its settled state (the MuJoCo engine's trials).

    Args:
        model: the compiled scene (its friction is changed during a trial and restored after it).
        ids: the scene's resolved ids.
        config: simulator settings.
        settled_state: the object at rest, as saved by ``mj_getState(..., mjSTATE_INTEGRATION)``.
        about: what MuJoCo's warnings during a trial name (``object 'urdfs:22'``).
    """

    def __init__(
        self, model: mujoco.MjModel, ids: SceneIds, config: SimConfig, settled_state: np.ndarray, about: str
    ) -> None:
        self.model = model
        self.about = about
        self.ids = ids
        self.config = config
        self.data = mujoco.MjData(model)
        self._settled = settled_state.copy()
        mujoco.mj_setState(model, self.data, self._settled, STATE_SPEC)
        mujoco.mj_forward(model, self.data)
        # The trial's friction factor scales the geoms whose friction a gripper-object contact uses: the pads
        # and the object under MuJoCo's larger-of-two rule (``uniform``), the object alone under ``object``.
        if config.settings.friction_model == "object":
            self._friction_geoms = ids.object_geoms.copy()
        else:
            self._friction_geoms = np.concatenate([ids.object_geoms, np.array(ids.pad_geoms)])
        self._base_friction = model.geom_friction[self._friction_geoms, 0].copy()
        self._base_mass = float(model.body_mass[ids.object_body])
        self._base_inertia = model.body_inertia[ids.object_body].copy()
        roles = np.full(model.ngeom + 1, _ROLE_OTHER, dtype=np.int8)
        roles[ids.object_geoms] = _ROLE_OBJECT
        roles[ids.pad_geoms[0]] = _ROLE_PAD_LEFT
        roles[ids.pad_geoms[1]] = _ROLE_PAD_RIGHT
        self._roles = roles
        self._touch = ids.touch_sensor
        self._object_z = int(ids.object_qpos.start) + 2
        self._rollout = rollout.Rollout(nthread=0)  # on the calling thread
        self._state_size = mujoco.mj_stateSize(model, ROLLOUT_STATE)
        self._inputs_size = mujoco.mj_stateSize(model, ROLLOUT_INPUTS)
        self._full_state_size = mujoco.mj_stateSize(model, STATE_SPEC)
        qpos_at = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)  # where qpos starts in a state
        self._state_object_z = qpos_at + self._object_z
        self._finger_v = [int(v) for v in ids.finger_qvel]
        self._driver = get_robot(config.robot).driver(config)
        self._dt = model.opt.timestep
        transport = config.settings.transport
        moved = np.zeros((0, 3)) if transport is None else transport.offsets(self._dt)
        self._transport = np.c_[moved, np.zeros(len(moved))]  # x, y, z offsets (metres), yaw unchanged
        self._unstable_in: str | None = None  # the phase of the trial's first instability warning

    def execute(
        self, grasp: WorldGrasp, perturbation: Perturbation, observer: StepObserver | None = None
    ) -> TrialResult:
        """Execute one trial of ``grasp`` under ``perturbation``; ``observer`` is called after every step."""
        with warnings_about(self.about):
            return self._execute(grasp, perturbation, observer)

    def _execute(self, grasp: WorldGrasp, perturbation: Perturbation, observer: StepObserver | None) -> TrialResult:
        unreachable = self._reset(grasp, perturbation)
        try:
            if unreachable is not None:
                return self._unreachable(unreachable, perturbation)
            touched = self._descend(observer)
            self._check_stability(DESCENT)
            touched |= self._close(grasp, observer)
            self._check_stability(CLOSE)
            touched_late, max_z, lost_in = self._lift_hold_and_carry(perturbation.executed(grasp)[2], observer)
            max_lift = float(max_z - self._start_pos[2])
            return self._measure(touched or touched_late, max_lift, lost_in, perturbation, self.config.trial)
        finally:
            self.model.geom_friction[self._friction_geoms, 0] = self._base_friction
            self.model.body_mass[self.ids.object_body] = self._base_mass
            self.model.body_inertia[self.ids.object_body] = self._base_inertia

    def grip(self, grasp: WorldGrasp, perturbation: Perturbation) -> mujoco.MjData:
        """Run a trial of ``grasp`` up to the end of closing (descend, close, squeeze) and return the data with
        the object between the pads, for measurements on a held object; the model keeps this trial's friction
        and mass until the next trial.

        Raises:
            ValueError: the robot cannot reach the grasp.
        """
        unreachable = self._reset(grasp, perturbation)
        if unreachable is not None:
            raise ValueError(unreachable)
        with warnings_about(self.about):
            self._descend(None)
            self._close(grasp, None)
        return self.data

    def _unreachable(self, reason: str, perturbation: Perturbation) -> TrialResult:
        """A trial the robot cannot execute: reported as such (``sim_error``), never a success, score −1."""
        return judge(NOTHING_MEASURED, reason, perturbation, self.config.trial)

    # -- phases -------------------------------------------------------------------------------------------

    def _reset(self, grasp: WorldGrasp, perturbation: Perturbation) -> str | None:
        """Restore the resting state, apply the perturbation, place the gripper at the approach pose and plan
        the descent, the lift and the carry; the reason the robot cannot reach them, if it cannot."""
        model, data, ids = self.model, self.data, self.ids
        mujoco.mj_setState(model, data, self._settled, STATE_SPEC)
        model.geom_friction[self._friction_geoms, 0] = self._base_friction * perturbation.friction_scale
        model.body_mass[ids.object_body] = self._base_mass * perturbation.mass_scale
        model.body_inertia[ids.object_body] = self._base_inertia * perturbation.mass_scale
        self._move_object(perturbation)
        x, y, yaw = perturbation.executed(grasp)
        approach = np.array([x, y, grasp.approach_height, yaw])
        at_grasp = np.array([x, y, grasp.position[2], yaw])
        lifted = np.array([x, y, grasp.position[2] + self.config.trial.lift_height, yaw])
        trial, dt = self.config.trial, self._dt
        descent_steps = max(1, math.ceil(abs(grasp.approach_height - grasp.position[2]) / (trial.descend_speed * dt)))
        lift_steps = max(1, math.ceil(trial.lift_height / (trial.lift_speed * dt)))
        motion = self._driver.plan(approach, at_grasp, lifted, (descent_steps, lift_steps), lifted + self._transport)
        if isinstance(motion, str):
            where = {APPROACH: approach, CARRY: lifted}.get(motion, at_grasp)
            return f"unreachable by the {self.config.robot} robot: {motion} {np.round(where, 3).tolist()}"
        self._descent, self._lift, self._carry = motion.descent, motion.lift, motion.carry
        data.qpos[ids.pose_qpos] = motion.start
        data.qpos[ids.finger_qpos] = grasp.opening / 2.0
        data.qvel[ids.pose_qvel] = 0.0
        data.qvel[ids.finger_qvel] = 0.0
        data.ctrl[ids.pose_actuators] = motion.start
        data.ctrl[ids.opening_actuator] = grasp.opening
        clear_warnings(data)
        self._unstable_in = None
        return None

    def _move_object(self, perturbation: Perturbation) -> None:
        """Shift and turn the resting object (a flat move keeps it resting) and record its start pose."""
        qpos = self.data.qpos[self.ids.object_qpos]
        if perturbation.moves_object:
            half = math.radians(perturbation.object_dyaw_deg) / 2.0
            turn = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
            quat = np.empty(4)
            mujoco.mju_mulQuat(quat, turn, qpos[3:])
            qpos[:3] += (perturbation.object_dx, perturbation.object_dy, 0.0)
            qpos[3:] = quat
            self.data.qpos[self.ids.object_qpos] = qpos
        self._start_pos, self._start_quat = qpos[:3].copy(), qpos[3:].copy()

    def _step(self, k: int, touched: bool, observer: StepObserver | None) -> bool:
        """Step once and call ``observer``; returns ``touched`` (so far), or at a checked step ``k`` (every
        :data:`TOUCH_CHECK_PERIOD`-th) whether the gripper touches the object now."""
        mujoco.mj_step(self.model, self.data)
        if observer is not None:
            observer(self.data)
        return touched or (k % TOUCH_CHECK_PERIOD == 0 and self._touching())

    def _touching(self) -> bool:
        """Whether any contact of the last step joins a robot geom and an object geom (the scene's touch sensor)."""
        return bool(self.data.sensordata[self._touch] > 0)

    def _checkpoints(self, count: int, observer: StepObserver | None) -> Iterator[None]:
        """Step ``count`` times, pausing after steps 1, 1 + P, 1 + 2P, … (P = :data:`TOUCH_CHECK_PERIOD`), the
        moments :meth:`_step` checks at, for the caller to look at the state. Without an observer the steps
        between two pauses are one ``mj_step`` call (the same steps, less Python); with one, each step is."""
        done = 0
        while done < count:
            run = 1 if done == 0 else min(TOUCH_CHECK_PERIOD, count - done)
            if observer is None:
                mujoco.mj_step(self.model, self.data, nstep=run)
            else:
                for _ in range(run):
                    mujoco.mj_step(self.model, self.data)
                    observer(self.data)
            done += run
            if (done - 1) % TOUCH_CHECK_PERIOD == 0:
                yield

    def _steps(self, count: int, observer: StepObserver | None) -> bool:
        """Step ``count`` times; True if the gripper touched the object at a checked step (:meth:`_checkpoints`)."""
        touched = False
        for _ in self._checkpoints(count, observer):
            touched = touched or self._touching()
        return touched

    def _follow(self, path: np.ndarray, observer: StepObserver | None) -> tuple[bool, float]:
        """Step once per row of ``path``, the pose servos' targets (:meth:`_run`); returns (touched at a checked
        step, the highest object z after any step, metres)."""
        controls = np.repeat(self.data.ctrl[None], len(path), axis=0)
        controls[:, self.ids.pose_actuators] = path
        states, sensed = self._run(controls, observer)
        checked = sensed[TOUCH_CHECK_PERIOD - 1 :: TOUCH_CHECK_PERIOD, self._touch]
        return bool((checked > 0).any()), float(states[:, self._state_object_z].max())

    def _run(self, controls: np.ndarray, observer: StepObserver | None) -> tuple[np.ndarray, np.ndarray]:
        """Step once per row of ``controls`` (every actuator's); returns the state after each step
        (:data:`ROLLOUT_STATE`) and the sensors' readings, (steps, state size) and (steps, sensors).

        Without an observer the steps are one ``mujoco.rollout`` call on this data: the very steps ``mj_step``
        takes one by one, without Python (or its lock) between them. The rollout sets the state and the warm
        start it is given, zeroes the warning counts, resets every input it is not given, and stops at the first
        warning; so it is given the other inputs (applied forces, …) beside the controls, the counts are put back
        after it, and a path on which MuJoCo warned is stepped again from its start one step at a time, as it is
        with an observer (each step an ``mj_step``, then ``observer``). The data ends after the last step, its
        controls the last row's."""
        model, data, steps = self.model, self.data, len(controls)
        states = np.empty((steps, self._state_size))
        sensed = np.empty((steps, model.nsensordata))
        if observer is None:
            before = np.empty(self._full_state_size)
            mujoco.mj_getState(model, data, before, STATE_SPEC)
            counts = data.warning.number.copy()
            start = np.empty((1, self._state_size))
            mujoco.mj_getState(model, data, start[0], ROLLOUT_STATE)
            inputs = np.empty(self._inputs_size)
            mujoco.mj_getState(model, data, inputs, ROLLOUT_INPUTS)
            rows = np.repeat(inputs[None], steps, axis=0)
            rows[:, : model.nu] = controls  # the controls lead the inputs
            self._rollout.rollout(
                [model],
                [data],
                start,
                rows[None],
                control_spec=ROLLOUT_INPUTS,
                skip_checks=True,
                nstep=steps,
                initial_warmstart=data.qacc_warmstart[None].copy(),
                state=states[None],
                sensordata=sensed[None],
            )
            warned = data.warning.number.any()
            data.warning.number[:] = counts
            if not warned:
                data.ctrl[:] = controls[-1]
                return states, sensed
            mujoco.mj_setState(model, data, before, STATE_SPEC)  # back to the path's start, warm start and all
        for row, state, sensors in zip(controls, states, sensed, strict=True):
            data.ctrl[:] = row
            mujoco.mj_step(model, data)
            if observer is not None:
                observer(data)
            mujoco.mj_getState(model, data, state, ROLLOUT_STATE)
            sensors[:] = data.sensordata
        return states, sensed

    def _descend(self, observer: StepObserver | None) -> bool:
        touched, _ = self._follow(self._descent, observer)
        return self._steps(round(PHASES.dwell / self._dt), observer) or touched

    def _close(self, grasp: WorldGrasp, observer: StepObserver | None) -> bool:
        """Command the opening to zero until the fingers stop (on the object or fully closed)."""
        data = self.data
        data.ctrl[self.ids.opening_actuator] = 0.0
        timeout = grasp.opening / self.config.gripper.closing_speed + self.config.trial.close_timeout_margin
        max_steps = math.ceil(timeout / self._dt)
        min_steps = round(PHASES.min_close / self._dt)
        left, right = self._finger_v
        still, touched = 0, False
        qvel = data.qvel
        for k in range(max_steps):
            touched = self._step(k, touched, observer)
            still = still + 1 if abs(qvel[left] + qvel[right]) < STILL_SPEED else 0
            if k >= min_steps and still >= STILL_STEPS:
                break
        return self._steps(round(PHASES.squeeze / self._dt), observer) or touched

    def _lift_hold_and_carry(self, yaw: float, observer: StepObserver | None) -> tuple[bool, float, str | None]:
        """Lift, hold, then the world's transport and shake (the grasp's closing axis at ``yaw`` radians); returns
        (touched, highest object z in metres, the first phase at whose end the object was not held up)."""
        touched, max_z = self._follow(self._lift, observer)
        lost_in = self._lost_unless_held(LIFT)
        max_z = max(max_z, self._hold(round(self.config.trial.hold_time / self._dt), observer))
        held = self._lost_unless_held(HOLD)  # checked even after a loss: it notes an instability of the hold
        lost_in = lost_in or held
        settings = self.config.settings
        if settings.transport is not None and lost_in is None:  # an object already lost is not carried
            touched_here, highest = self._follow(self._carry, observer)
            touched, max_z = touched or touched_here, max(max_z, highest)
            lost_in = self._lost_unless_held(TRANSPORT)
        if settings.shake is not None and lost_in is None:
            touched |= self._shake(settings.shake, yaw, observer)
            lost_in = self._lost_unless_held(SHAKE)
        return touched, float(max_z), lost_in

    def _hold(self, steps: int, observer: StepObserver | None) -> float:
        """Step ``steps`` times with the controls as they are; the highest object z seen at the checked steps
        (:meth:`_checkpoints`) and the last, metres."""
        data, object_z = self.data, self._object_z
        max_z = -math.inf
        for _ in self._checkpoints(steps, observer):
            max_z = max(max_z, data.qpos[object_z])
        return max(max_z, data.qpos[object_z])

    def _shake(self, shake: ShakeConfig, yaw: float, observer: StepObserver | None) -> bool:
        """Tug the object's centre of mass with each of the shake's forces in turn, the arm holding still, until the
        object falls out of the hand (checked every :data:`TOUCH_CHECK_PERIOD` steps: a free object is not pushed
        on); True if the gripper touched the object at a checked step."""
        body = self.ids.object_body
        weight = float(self.model.body_mass[body]) * abs(self.config.physics.gravity)
        touched, in_hand = False, True
        for force in shake.tugs(yaw, weight):
            self.data.xfrc_applied[body, :3] = force
            steps = round(shake.tug_time / self._dt)
            for done in range(0, steps, TOUCH_CHECK_PERIOD):
                touched |= self._steps(min(TOUCH_CHECK_PERIOD, steps - done), observer)
                in_hand = self._still_up()
                if not in_hand:  # out of the hand: nothing shakes it any more
                    break
            if not in_hand:
                break
        self.data.xfrc_applied[body, :3] = 0.0
        return self._steps(round(shake.settle_time / self._dt), observer) or touched

    def _still_up(self) -> bool:
        """Whether the object is still as high as a held one must be (:func:`~grasprefine.sim.trial.risen`; pad
        contacts flicker step to step, a fallen object's height does not)."""
        return risen(float(self.data.qpos[self._object_z] - self._start_pos[2]), self.config.trial)

    def _check_stability(self, phase: str) -> None:
        """At the end of ``phase``: note it as the phase the physics became unstable in, if MuJoCo raised its
        first instability warning of the trial in it."""
        if self._unstable_in is None and raised_warnings(self.data):
            self._unstable_in = phase

    def _lost_unless_held(self, phase: str) -> str | None:
        """``phase`` if the gripper does not hold the object up now (:func:`~grasprefine.sim.trial.holding`)."""
        self._check_stability(phase)
        data, ids = self.data, self.ids
        left, right = _pads_holding(data, self._roles)
        lift = float(data.qpos[self._object_z] - self._start_pos[2])
        opening = float(data.qpos[ids.finger_qpos].sum())
        return None if holding(lift, left, right, opening, self.config.trial) else phase

    # -- judging ------------------------------------------------------------------------------------------

    def _measure(
        self, touched: bool, max_lift: float, lost_in: str | None, perturbation: Perturbation, trial: TrialConfig
    ) -> TrialResult:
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
            lost_in=lost_in,
        )
        return judge(measured, self._sim_error(), perturbation, trial)

    def _sim_error(self) -> str | None:
        """MuJoCo's own instability warnings raised during the trial, then the checks every engine makes."""
        data, ids = self.data, self.ids
        raised = raised_warnings(data)
        if raised:  # every phase a trial runs ends with a check, so the phase is known
            return f"physics unstable in the {self._unstable_in} (MuJoCo warning {', '.join(raised)})"
        finite = bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
        position, velocity = data.qpos[ids.object_qpos][:3], data.qvel[ids.object_qvel][:3]
        return simulation_error(finite, position, velocity, self._start_pos, self.config.trial)


def _pads_holding(data: mujoco.MjData, roles: np.ndarray) -> tuple[bool, bool]:
    """Whether the object touches the left and the right pad."""
    if data.ncon == 0:
        return False, False
    pair_roles = roles[data.contact.geom[: data.ncon]]
    with_object = (pair_roles == _ROLE_OBJECT).any(axis=1)
    left = bool((with_object & (pair_roles == _ROLE_PAD_LEFT).any(axis=1)).any())
    right = bool((with_object & (pair_roles == _ROLE_PAD_RIGHT).any(axis=1)).any())
    return left, right
