"""The grasp simulator of one object: settle once, image once, then run any number of grasp trials.

>>> sim = GraspSimulator("box:0.04x0.04x0.04")          # doctest: +SKIP
>>> result = sim.evaluate(GraspRect(320, 240, 0, 70), trials=3, seed=0)  # doctest: +SKIP
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import queue
from collections import deque
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from grasprefine._mujoco import clear_warnings, mujoco, raised_warnings, warnings_about
from grasprefine.geometry import min_caliper_width, quat_geodesic_angle
from grasprefine.objects import Material, ObjectConfig, ObjectModel, load_object
from grasprefine.robots import get_robot
from grasprefine.sim.camera import OverheadImage, camera_model
from grasprefine.sim.config import SimConfig
from grasprefine.sim.engine import Engine, ObjectExcludedError, SettleReport, Trial
from grasprefine.sim.grasp import STATE_SPEC, StepObserver, TrialRunner
from grasprefine.sim.render import SideViewRecorder, render_overhead
from grasprefine.sim.scene import build_model
from grasprefine.sim.trial import PARK_HEIGHT, Perturbation
from grasprefine.types import GraspRect, SimulationError, TrialResult, WorldGrasp

__all__ = ["GraspSimulator", "ObjectExcludedError", "SettleReport"]


class GraspSimulator(Engine):
    """One object on the table, settled, imaged by the overhead camera, ready for grasp trials.

    The MuJoCo :class:`~grasprefine.sim.engine.Engine`, for any robot of :data:`grasprefine.robots.ROBOTS`:
    :meth:`execute_batch` runs trials on threads, each on its own copy of the model; :meth:`evaluate` runs a
    grasp's seeded trials.

    Args:
        obj: an object specification string (see :func:`grasprefine.objects.load_object`) or a loaded model.
        config: simulator settings.
        object_config: how to load ``obj`` when it is a string (default: with the world's material defaults,
            ``config.settings.materials``); when given, it is used as it is.

    Raises:
        ObjectError: the object cannot be loaded.
        SimulationError: the scene cannot be compiled or the object never comes to rest.
    """

    def __init__(
        self,
        obj: str | ObjectModel,
        config: SimConfig | None = None,
        object_config: ObjectConfig | None = None,
    ) -> None:
        self.config = config or SimConfig()
        if isinstance(obj, str):
            obj = load_object(obj, object_config or ObjectConfig(materials=self.config.settings.materials))
        self.object = obj
        self._about = f"object {obj.name!r}"  # what MuJoCo's warnings while simulating it name
        try:
            self.model, self.ids = build_model(self.object, self.config)
        except ValueError as exc:
            raise SimulationError(str(exc)) from exc
        data = mujoco.MjData(self.model)
        self.settle = self._settle(data)
        self._settled_state = _get_state(self.model, data)
        self.image: OverheadImage = render_overhead(self.model, data, self.ids, self.config.camera)
        self.camera = self.image.camera
        self._runner = TrialRunner(self.model, self.ids, self.config, self._settled_state, self._about)
        self._min_width = self._footprint_min_width(data)
        self._extra_runners: list[TrialRunner] = []
        self._thread_pool: ThreadPoolExecutor | None = None
        self._pool_size = 0

    @property
    def object_material(self) -> Material:
        """The object's mass and friction as the MuJoCo model uses them, each with its source.

        Under the ``object`` friction model the friction is the object's material; under ``uniform`` it is
        ``PhysicsConfig.friction`` whatever the object's description says (the ``paper`` world).
        """
        body, geom = self.ids.object_body, int(self.ids.object_geoms[0])
        sliding, torsional, rolling = (float(v) for v in self.model.geom_friction[geom])
        material = self.object.material
        if self.config.settings.friction_model == "object":
            sources = (material.friction_source, material.spinning_friction_source, material.rolling_friction_source)
        else:
            sources = (f"SimConfig.physics.friction ({self.config.world} world, uniform friction model)",) * 3
        return Material(
            mass_kg=float(self.model.body_mass[body]),
            friction=sliding,
            spinning_friction=torsional,
            rolling_friction=rolling,
            mass_source=material.mass_source,
            friction_source=sources[0],
            spinning_friction_source=sources[1],
            rolling_friction_source=sources[2],
        )

    # -- set-up -------------------------------------------------------------------------------------------

    def _settle(self, data: mujoco.MjData) -> SettleReport:
        """Drop the object and step until it is at rest: no point of it moves faster than ``settle_speed``,
        either at this instant or on average over the last 0.1 s (light objects on an edge can chatter in
        place, with an instantaneous speed that never decays while their pose stays put).

        The gripper is parked out of the camera's view meanwhile; the world's settling damping acts on the
        object and is removed afterwards.

        Raises:
            SimulationError: MuJoCo warned of an instability, the object did not come to rest in time, or it
                came to rest below the table or (partly) outside the overhead camera's view.
        """
        model, ids = self.model, self.ids
        park = get_robot(self.config.robot).driver(self.config).joints(np.array([0.0, 0.0, PARK_HEIGHT, 0.0]))
        if park is None:
            raise SimulationError(f"the {self.config.robot} robot cannot reach its parking pose above the table")
        data.qpos[ids.pose_qpos] = park
        data.qpos[ids.finger_qpos] = self.config.gripper.max_opening / 2
        data.ctrl[ids.pose_actuators] = park
        data.ctrl[ids.opening_actuator] = self.config.gripper.max_opening
        undamped = model.dof_damping[ids.object_qvel].copy()
        model.dof_damping[ids.object_qvel] = self._settle_damping()
        try:
            with warnings_about(self._about):
                report = self._step_to_rest(data)
        finally:
            model.dof_damping[ids.object_qvel] = undamped
        self._check_on_table(data)
        return report

    def _settle_damping(self) -> np.ndarray:
        """Damping of the object's six free-joint velocities while settling: the world's rate times the mass
        (N·s/m, linear) and times the mean principal moment of inertia (N·m·s/rad, angular)."""
        rate = self.config.settings.settle_damping
        body = self.ids.object_body
        mass, moment = float(self.model.body_mass[body]), float(self.model.body_inertia[body].mean())
        return rate * np.array([mass] * 3 + [moment] * 3)

    def _step_to_rest(self, data: mujoco.MjData) -> SettleReport:
        model, ids, scene = self.model, self.ids, self.config.scene
        check_every = 10
        window = 5  # checks, i.e. 0.1 s at the 2 ms default timestep
        # Speed bound of any point of the object: |v| + |ω| r, r its largest distance from the centre of mass.
        radius = float(np.linalg.norm(self.object.vertices - self.object.mass_properties().com, axis=1).max())
        max_steps = math.ceil(scene.settle_max_time / model.opt.timestep)
        min_steps = math.ceil(scene.settle_min_time / model.opt.timestep)
        poses: deque[np.ndarray] = deque(maxlen=window + 1)
        clear_warnings(data)
        for step in range(1, max_steps + 1):
            mujoco.mj_step(model, data)
            if step % check_every:
                continue
            pose = data.qpos[ids.object_qpos].copy()
            velocity = data.qvel[ids.object_qvel]
            raised = raised_warnings(data)
            if raised:
                warned = ", ".join(raised)
                raise SimulationError(f"object {self.name!r}: physics unstable while settling (MuJoCo {warned})")
            if not (np.isfinite(velocity).all() and np.isfinite(pose).all()):
                raise SimulationError(f"object {self.name!r}: physics diverged while settling")
            poses.append(pose)
            if step < min_steps:
                continue
            instant = np.linalg.norm(velocity[:3]) + np.linalg.norm(velocity[3:]) * radius
            average = math.inf
            if len(poses) == poses.maxlen:
                moved = np.linalg.norm(pose[:3] - poses[0][:3]) + quat_geodesic_angle(poses[0][3:], pose[3:]) * radius
                average = moved / (window * check_every * model.opt.timestep)
            if min(instant, average) < scene.settle_speed:
                return SettleReport(step * model.opt.timestep, tuple(pose[:3]), tuple(pose[3:]))
        raise SimulationError(
            f"object {self.name!r} did not come to rest within {scene.settle_max_time} s "
            f"(speed still above {scene.settle_speed})"
        )

    def _check_on_table(self, data: mujoco.MjData) -> None:
        """Raise unless the resting object's centre of mass is above the table and all of it is in the overhead
        camera's view of the table (what the labeller must see). Computed on a copy of ``data``, which keeps
        the settled state exactly as the last step left it."""
        data = copy.copy(data)
        mujoco.mj_kinematics(self.model, data)
        com = data.xipos[self.ids.object_body]
        if com[2] < 0.0:
            raise SimulationError(f"object {self.name!r} fell through the table while settling")
        camera = camera_model(self.config.camera)
        half_view = camera.position[2] * np.array([camera.cx / camera.fx, camera.cy / camera.fy])
        if (np.abs(self._object_points(data)[:, :2]) > half_view).any():
            raise SimulationError(
                f"object {self.name!r} rolled out of the overhead camera's view while settling "
                f"(centre of mass at {np.round(com, 3).tolist()} m)"
            )

    def _object_points(self, data: mujoco.MjData) -> np.ndarray:
        """Every vertex of the object's collision pieces in the world frame, (n, 3) metres (after kinematics)."""
        points = []
        for geom in self.ids.object_geoms:
            mesh = self.model.geom_dataid[geom]
            start, count = self.model.mesh_vertadr[mesh], self.model.mesh_vertnum[mesh]
            local = self.model.mesh_vert[start : start + count]
            points.append(local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom])
        return np.concatenate(points)

    def _footprint_min_width(self, data: mujoco.MjData) -> float:
        """Narrowest width of the settled object's top-view silhouette (convex hull), metres."""
        mujoco.mj_forward(self.model, data)
        return min_caliper_width(self._object_points(data)[:, :2])[0]

    # -- grasps -------------------------------------------------------------------------------------------

    def execute(
        self, grasp: WorldGrasp, perturbation: Perturbation, observer: StepObserver | None = None
    ) -> TrialResult:
        """Execute ``grasp`` once under an explicit perturbation (e.g. :meth:`Perturbation.draw_robust`);
        ``observer`` is called after every step."""
        return self._runner.execute(grasp, perturbation, observer)

    def grip(self, grasp: WorldGrasp, perturbation: Perturbation | None = None) -> mujoco.MjData:
        """The object held: a trial of ``grasp`` up to the end of closing (see :meth:`TrialRunner.grip`), for
        measurements such as the holding force. The next :meth:`execute` starts afresh from the settled state."""
        return self._runner.grip(grasp, perturbation or Perturbation())

    def seeded_trial(
        self, grasp: WorldGrasp, seed: int, trial_index: int, observer: StepObserver | None = None
    ) -> TrialResult:
        """Trial ``trial_index`` of ``grasp``'s seeded series: the perturbation drawn from ``(seed, trial_index)``."""
        perturbation = Perturbation.draw(self.config.trial, seed, trial_index)
        return dataclasses.replace(self._runner.execute(grasp, perturbation, observer), seed=seed)

    def execute_batch(self, trials: Sequence[Trial], workers: int | None = None) -> list[TrialResult]:
        """Every trial, spread over ``workers`` threads (default: one per core, at most one per trial).

        Each thread runs trial after trial as it comes free (a trial lost in the lift takes a fraction of a
        held one's time), on one of ``workers`` runners, each with its own copy of the model (trials change its
        friction) and its own data; MuJoCo releases the GIL while stepping. Results are in the given order and
        identical to serial ones.
        """
        workers = max(1, min(workers or os.cpu_count() or 1, len(trials)))
        if workers == 1:
            return [self._runner.execute(grasp, perturbation) for grasp, perturbation in trials]
        free: queue.SimpleQueue[TrialRunner] = queue.SimpleQueue()
        for runner in self._runners(workers):
            free.put(runner)

        def run(trial: Trial) -> TrialResult:
            runner = free.get()  # one is free: no more trials run at once than there are threads and runners
            try:
                return runner.execute(*trial)
            finally:
                free.put(runner)

        return list(self._pool(workers).map(run, trials))

    def _runners(self, count: int) -> list[TrialRunner]:
        """The main trial runner and ``count - 1`` more, each on its own copy of the model."""
        while len(self._extra_runners) < count - 1:
            model = copy.copy(self.model)
            self._extra_runners.append(TrialRunner(model, self.ids, self.config, self._settled_state, self._about))
        return [self._runner, *self._extra_runners[: count - 1]]

    def _pool(self, workers: int) -> ThreadPoolExecutor:
        if self._thread_pool is None or self._pool_size < workers:
            self.close()
            self._thread_pool = ThreadPoolExecutor(workers, thread_name_prefix="grasprefine-trials")
            self._pool_size = workers
        return self._thread_pool

    def close(self) -> None:
        """Stop the trial threads (they are also stopped when the simulator is garbage-collected)."""
        super().close()
        if self._thread_pool is not None:
            self._thread_pool.shutdown()
            self._thread_pool = None

    def record_video(self, rect: GraspRect, path: str, seed: int = 0, fps: float = 30.0) -> TrialResult:
        """Run trial 0 of ``rect`` while filming it from the side; writes the clip to ``path``."""
        recorder = SideViewRecorder(self.model, self.ids, fps=fps)
        try:
            result = self.seeded_trial(self.to_world(rect), seed, 0, observer=recorder)
            recorder.write(path)
        finally:
            recorder.close()
        return result


def _get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state
