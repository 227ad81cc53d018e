"""Physics against known answers: grasps that must succeed, misses that must score -1, and the gripper's limits."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import dexnet_meshes, rect_at

from grasprefine.objects import DecompositionConfig, ObjectConfig
from grasprefine.sim import (
    GraspSimulator,
    GripperConfig,
    ObjectExcludedError,
    Perturbation,
    PhysicsConfig,
    SimConfig,
    TrialConfig,
)
from grasprefine.types import GraspRect, Outcome, SimulationError


def test_centred_grasp_on_a_cube_succeeds_with_little_rotation(cube_sim):
    result = cube_sim.evaluate(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07), trials=3, seed=0)
    assert result.success
    assert len(result.trials) == 3
    for trial in result.trials:
        assert trial.success and trial.outcome is Outcome.LIFTED_STABLE
        assert trial.rotation_deg < 5.0
        assert trial.score > 0.97
        assert trial.lift_m == pytest.approx(0.1, abs=0.01)
        assert trial.final_opening_m == pytest.approx(0.04, abs=0.002)  # pads barely sink into the cube
    assert result.score > 0.97


def test_grasp_ten_centimetres_away_is_a_clean_miss(cube_sim):
    result = cube_sim.evaluate(rect_at(cube_sim, 0.10, 0.0, 0.0, 0.07), trials=3, seed=0)
    assert not result.success
    for trial in result.trials:
        assert trial.outcome is Outcome.NO_LIFT
        assert not trial.touched
        assert trial.score == -1.0
    assert result.score == -1.0


def test_miss_goes_down_to_the_table_but_not_into_it(cube_sim):
    world = cube_sim.to_world(rect_at(cube_sim, 0.10, 0.0, 0.0, 0.07))
    assert world.position[2] == pytest.approx(cube_sim.config.trial.table_clearance)
    assert world.surface_height == 0.0


def test_centred_bar_grasp_beats_a_grasp_near_its_end(bar_sim):
    centred = bar_sim.evaluate(rect_at(bar_sim, 0.0, 0.0, 90.0, 0.06), trials=3, seed=0)
    near_end = bar_sim.evaluate(rect_at(bar_sim, 0.088, 0.0, 90.0, 0.06), trials=3, seed=0)
    assert centred.success
    assert centred.score > near_end.score
    mean_rotation = [np.mean([t.rotation_deg for t in r.trials]) for r in (centred, near_end)]
    assert mean_rotation[0] < mean_rotation[1]


def test_heavy_bar_grasped_off_centre_pivots_on_its_far_end_and_is_lifted_rotated():
    # 0.54 kg bar, 5 N per pad: gravity's torque about the closing axis, 0.54 · 9.81 · 0.05 ≈ 0.26 N·m, is
    # five times what the pads' torsional friction resists (2 · 0.005 m · 5 N), so the bar turns in the grip
    # until its far end rests on the table: lifting the grasp 0.1 m at 0.15 m from that end tilts it by
    # asin(0.1 / 0.15) ≈ 42° and raises its centre by 0.1 · 0.1 / 0.15 ≈ 67 mm, above the 50 mm for success.
    config = SimConfig(gripper=GripperConfig(grip_force=5.0))
    sim = GraspSimulator("box:0.2x0.03x0.03", config, ObjectConfig(density=3000.0))
    result = sim.evaluate(rect_at(sim, 0.05, 0.0, 90.0, 0.06), trials=3, seed=0)
    for trial in result.trials:
        assert trial.success and trial.outcome is Outcome.LIFTED_ROTATED
        assert 35.0 < trial.rotation_deg < 45.0
        assert 0.055 < trial.lift_m < 0.07
        assert trial.score == pytest.approx(1.0 - trial.rotation_deg / 180.0, abs=1e-12)


def test_cube_that_slips_out_of_a_weak_grip_is_dropped():
    # 1.37 kg cube, 10 N per pad, friction 0.75: the pads hold 2 · 0.75 · 10 = 15 N against a 13.5 N weight,
    # enough to lift it but not to stop it creeping down through the grip until it is back on the table.
    config = SimConfig(gripper=GripperConfig(grip_force=10.0))
    sim = GraspSimulator("box:0.07x0.07x0.07", config, ObjectConfig(density=4000.0))
    world = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.1))
    trial = sim.execute(world, Perturbation(friction_scale=0.75))
    assert not trial.success and trial.outcome is Outcome.DROPPED
    assert trial.max_lift_m > 0.05 and trial.lift_m < 0.005
    assert trial.touched and trial.score == pytest.approx(-1.0 + trial.rotation_deg / 180.0, abs=1e-12)
    assert sim.execute(world, Perturbation()).outcome is Outcome.LIFTED_STABLE  # friction 1: 20 N holds it


def test_grasp_along_the_bar_cannot_close_around_it(bar_sim):
    result = bar_sim.evaluate(rect_at(bar_sim, 0.0, 0.0, 0.0, 0.25), trials=1, seed=0)
    assert result.world.clipped and result.world.opening == pytest.approx(0.11)
    assert result.world.requested_opening > 0.2
    assert not result.success


def test_box_wider_than_the_opening_is_excluded():
    sim = GraspSimulator("box:0.15x0.15x0.05")
    assert sim.exceeds_gripper and sim.min_width_m == pytest.approx(0.15, abs=1e-3)
    rect = rect_at(sim, 0.0, 0.0, 0.0, 0.11)
    with pytest.raises(ObjectExcludedError, match="exceeds gripper opening"):
        sim.evaluate(rect)
    forced = sim.evaluate(rect, trials=3, seed=0, force=True)
    assert not forced.success
    assert all(t.outcome is Outcome.NO_LIFT for t in forced.trials)


def test_grip_force_bounds_the_liftable_weight():
    # A 1 kg block (9.8 N) with friction 1: two pads at 3 N hold at most ~6 N, two at 40 N up to ~80 N.
    heavy = ObjectConfig(density=4000.0)
    results = {}
    for force in (3.0, 40.0):
        sim = GraspSimulator("box:0.05x0.05x0.1", SimConfig(gripper=GripperConfig(grip_force=force)), heavy)
        results[force] = sim.evaluate(rect_at(sim, 0.0, 0.0, 0.0, 0.08), trials=1, seed=0)
    assert results[40.0].success
    assert not results[3.0].success


def test_same_grasps_in_two_orders_give_identical_json():
    rects = [GraspRect(320, 240, 0, 80), GraspRect(323, 236, 30, 70), GraspRect(316, 243, -60, 90)]
    sim = GraspSimulator("urdfs:1")
    forward = [json.dumps(sim.evaluate(r, trials=3, seed=5).to_dict()) for r in rects]
    backward = [json.dumps(sim.evaluate(r, trials=3, seed=5).to_dict()) for r in reversed(rects)]
    assert forward == list(reversed(backward))
    fresh = GraspSimulator("urdfs:1")
    assert json.dumps(fresh.evaluate(rects[1], trials=3, seed=5).to_dict()) == forward[1]


def test_trials_differ_by_their_seeded_perturbations(cube_sim):
    result = cube_sim.evaluate(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07), trials=3, seed=1)
    perturbations = [t.perturbation for t in result.trials]
    assert len({json.dumps(p, sort_keys=True) for p in perturbations}) == 3
    limits = cube_sim.config.trial
    for p in perturbations:
        assert abs(p["dx"]) <= limits.position_jitter and abs(p["dy"]) <= limits.position_jitter
        assert abs(p["dyaw_deg"]) <= limits.yaw_jitter_deg
        assert abs(p["friction_scale"] - 1.0) <= limits.friction_jitter
    other_seed = cube_sim.evaluate(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07), trials=3, seed=2)
    assert [t.perturbation for t in other_seed.trials] != perturbations


def test_a_simulation_error_is_never_a_success():
    # Any object speed counts as "shot away" with this limit: the grasp that succeeds above must now fail.
    config = SimConfig(trial=TrialConfig(max_object_speed=-1.0))
    sim = GraspSimulator("box:0.04x0.04x0.04", config)
    result = sim.evaluate(rect_at(sim, 0.0, 0.0, 0.0, 0.07), trials=1, seed=0)
    trial = result.trials[0]
    assert trial.sim_error is not None and "shot away" in trial.sim_error
    assert not trial.success and trial.score == -1.0


def test_low_object_grasp_stays_above_the_table():
    sim = GraspSimulator("box:0.1x0.03x0.008")
    world = sim.to_world(rect_at(sim, 0.0, 0.0, 90.0, 0.06))
    assert world.position[2] == pytest.approx(sim.config.trial.table_clearance)
    assert world.surface_height == pytest.approx(0.008, abs=1e-3)


def test_grasp_height_is_just_below_the_top(cube_sim):
    world = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07))
    assert world.surface_height == pytest.approx(0.04, abs=5e-4)
    assert world.position[2] == pytest.approx(0.04 - cube_sim.config.trial.grasp_depth, abs=5e-4)
    assert world.approach_height > world.surface_height
    assert world.opening == pytest.approx(0.07, abs=1e-6)


def test_settling_has_a_time_cap():
    from grasprefine.sim import SceneConfig
    from grasprefine.types import SimulationError

    with pytest.raises(SimulationError, match="did not come to rest"):
        GraspSimulator(
            "box:0.04x0.04x0.04",
            SimConfig(scene=SceneConfig(settle_min_time=0.0, settle_max_time=0.01, drop_height=0.05)),
        )


def test_grip_force_must_be_within_the_grippers_datasheet_range():
    from grasprefine.grippers import get_gripper
    from grasprefine.pipeline import RunConfig

    message = "grip_force 50: outside the rg2's datasheet range, 3–40 N"
    with pytest.raises(ValueError, match=f"^{message}$"):
        get_gripper(GripperConfig(grip_force=50.0))
    with pytest.raises(ValueError, match=f"^sim.gripper.{message}$"):  # a run's settings are refused when made
        RunConfig(sim=SimConfig(gripper=GripperConfig(grip_force=50.0)))
    with pytest.raises(SimulationError, match=message):  # and no scene is built with it
        GraspSimulator("box:0.04x0.04x0.04", SimConfig(gripper=GripperConfig(grip_force=50.0)))
    with pytest.raises(ValueError, match="model 'robotiq': choose one of 'rg2', 'robotiq-2f85'"):
        get_gripper(GripperConfig(model="robotiq"))


@pytest.mark.parametrize("spec", ["urdfs:0", "urdfs:7"])
def test_urdf_object_settles_renders_and_can_be_grasped(spec):
    sim = GraspSimulator(spec)
    assert sim.settle.time_s < sim.config.scene.settle_max_time
    assert sim.image.mask.sum() > 500
    rows, cols = np.nonzero(sim.image.mask)
    rect = GraspRect(cols.mean() + 0.5, rows.mean() + 0.5, 0.0, 100.0)
    result = sim.evaluate(rect, trials=3, seed=0)
    assert len(result.trials) == 3
    assert result.success, [t.outcome for t in result.trials]
    assert all(t.outcome is Outcome.LIFTED_STABLE and t.sim_error is None for t in result.trials)


@pytest.mark.skipif(not dexnet_meshes(), reason="../shared/datasets/dexnet_kit is not beside the project")
def test_dexnet_kit_mesh_settles_renders_and_can_be_grasped():
    fast = ObjectConfig(decomposition=DecompositionConfig(preprocess_resolution=30, mcts_iterations=30))
    sim = GraspSimulator(str(dexnet_meshes()[0]), object_config=fast)
    assert sim.image.mask.sum() > 200
    rows, cols = np.nonzero(sim.image.mask)
    width_px = sim.min_width_m * sim.camera.fx / 0.65 + 20
    rect = GraspRect(cols.mean() + 0.5, rows.mean() + 0.5, math.degrees(0.0), width_px)
    result = sim.evaluate(rect, trials=3, seed=0)
    assert result.success, [t.outcome for t in result.trials]
    assert len(result.trials) == 3 and all(t.sim_error is None for t in result.trials)


@pytest.mark.parametrize("robot", ["floating", "ur5"])
def test_trials_stepped_by_rollout_are_the_trials_stepped_one_by_one(robot):
    # Without an observer the waypoint paths (descent, lift, carry) run as one mujoco.rollout call each; with
    # one, every step is an mj_step from Python. Same steps from the same state: the same trial, to the bit, for
    # a grasp held through the carry and shake, one that turns in the hand, one shaken out of it, one that clips
    # the bar's end and lifts nothing, and a miss that touches nothing.
    bar = GraspSimulator("box:0.12x0.03x0.03", SimConfig(world="realistic", robot=robot))
    long_bar = GraspSimulator("box:0.16x0.03x0.03", SimConfig(world="realistic", robot=robot))
    shaken_out = {"floating": (long_bar, 0.07, 50.0), "ur5": (long_bar, 0.08, 70.0)}[robot]
    grasps = [(bar, 0.0, 90.0), (bar, 0.05, 60.0), shaken_out, (bar, 0.08, 0.0), (bar, 0.15, 0.0)]
    seen, steps = set(), []
    for sim, x, theta in grasps:
        world = sim.to_world(rect_at(sim, x, 0.0, theta, 0.06))
        for trial in range(2):
            stepped = sim.seeded_trial(world, seed=5, trial_index=trial, observer=lambda data: steps.append(1))
            assert sim.seeded_trial(world, seed=5, trial_index=trial) == stepped
            seen.add((stepped.outcome, stepped.touched, stepped.lost_in))
    assert {
        (Outcome.LIFTED_STABLE, True, None),
        (Outcome.LIFTED_ROTATED, True, None),
        (Outcome.DROPPED, True, "shake"),
        (Outcome.NO_LIFT, True, "lift"),
        (Outcome.NO_LIFT, False, "lift"),
    } <= seen
    assert len(steps) > 10 * 500  # the observed trials did run step by step


def test_a_rollout_steps_as_mj_step_does_with_the_data_s_forces_warnings_and_instabilities():
    # mujoco.rollout zeroes the warning counts, resets the inputs it is not given and stops at the first warning:
    # the trial's rollouts must carry the data's applied forces, keep the warnings counted so far (an instability
    # early in a trial is reported at its end), and step on past a warning as mj_step does.
    from grasprefine._mujoco import mujoco

    sim = GraspSimulator("box:0.04x0.04x0.04")
    runner, data = sim._runner, sim._runner.data
    lifted = data.qpos[runner.ids.object_qpos][2] + 0.0
    data.xfrc_applied[runner.ids.object_body, 2] = 5.0  # upwards, ≈ 17 times the 30 g cube's weight
    data.warning[mujoco.mjtWarning.mjWARN_INERTIA].number = 2
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    before = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, data, before, spec)
    steady = np.repeat(data.ctrl[None], 50, axis=0)
    broken = steady.copy()
    broken[20, 0] = np.nan  # a bad control at step 21: MuJoCo warns, zeroes the controls and steps on
    for controls in (steady, broken):
        mujoco.mj_setState(sim.model, data, before, spec)
        rolled, rolled_sensors = runner._run(controls, None)
        warnings = data.warning.number.copy()
        mujoco.mj_setState(sim.model, data, before, spec)
        data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number = 0
        stepped, stepped_sensors = runner._run(controls, lambda data: None)
        np.testing.assert_array_equal(rolled, stepped)
        np.testing.assert_array_equal(rolled_sensors, stepped_sensors)
        np.testing.assert_array_equal(warnings, data.warning.number)
        assert warnings[mujoco.mjtWarning.mjWARN_INERTIA] == 2
        assert (warnings[mujoco.mjtWarning.mjWARN_BADCTRL] > 0) == (controls is broken)
        assert rolled[-1, runner._state_object_z] > lifted + 0.005  # the force did lift the cube
        assert (data.xfrc_applied[runner.ids.object_body] == [0, 0, 5.0, 0, 0, 0]).all()
    assert len(np.unique(rolled[:, 0])) == 50  # past the warning, time went on: every step was stepped


def test_forced_instability_is_a_simulation_error_logged_and_leaves_no_mujoco_log(tmp_path, monkeypatch, caplog):
    # Mid-trial the object is given an absurd velocity: MuJoCo warns (huge velocity), resets the state, and the
    # trial must report it as its simulation error, never a success; the warning goes to logging, not a file.
    monkeypatch.chdir(tmp_path)
    sim = GraspSimulator("box:0.04x0.04x0.04")
    world = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.07))
    steps = []

    def blow_up(data):
        steps.append(data.time)
        if len(steps) == 300:
            data.qvel[sim.ids.object_qvel] = 1e12

    with caplog.at_level("DEBUG", logger="grasprefine.mujoco"):  # DEBUG: an earlier test may have warned of it
        trial = sim.execute(world, Perturbation(), observer=blow_up)
    assert trial.sim_error is not None and "mjWARN_BADQVEL" in trial.sim_error
    assert "unstable in the lift" in trial.sim_error  # the phase it happened in: step 300 of the trial, 0.6 s
    assert not trial.success and trial.score == -1.0
    assert any("unstable" in record.getMessage() for record in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    # The next trial starts from the settled state again and is clean.
    assert sim.execute(world, Perturbation()).outcome is Outcome.LIFTED_STABLE
    # MuJoCo's reset zeroed its warning counts and counted the warning once: a second blow-up on the same
    # simulator counts once again, and is an error all the same.
    steps.clear()
    again = sim.execute(world, Perturbation(), observer=blow_up)
    assert again.sim_error is not None and "mjWARN_BADQVEL" in again.sim_error and not again.success


def test_mujoco_warns_once_of_an_instability_and_of_each_other_kind_and_logs_repeats_at_debug_level(
    monkeypatch, caplog
):
    from grasprefine import _mujoco
    from grasprefine._mujoco import mujoco

    monkeypatch.setattr(_mujoco, "_warned", set())
    warning = mujoco.mjtWarning

    def worded(kind, dof, time):  # as MuJoCo words it: the time appended
        return f"{mujoco.mju_warningText(kind, dof)} Time = {time}."

    with caplog.at_level("DEBUG", logger="grasprefine.mujoco"):
        _mujoco._log_warning(worded(warning.mjWARN_BADQACC, 12, "1.2340"))
        _mujoco._log_warning(worded(warning.mjWARN_BADQACC, 3, "0.5000"))  # the same at another DOF and time
        _mujoco._log_warning(worded(warning.mjWARN_INERTIA, 7, "1.2360"))  # another instability
        _mujoco._log_warning("Unknown warning type Time = 2.0000.")  # no instability: no word of the trial
        _mujoco._log_warning("Unknown warning type Time = 3.0000.")
    records = [(r.levelname, r.getMessage()) for r in caplog.records]
    assert [level for level, _ in records] == ["WARNING", "DEBUG", "DEBUG", "WARNING", "DEBUG"]
    first, _, inertia, other, _ = (message for _, message in records)
    assert first.startswith(f"MuJoCo: {mujoco.mju_warningText(warning.mjWARN_BADQACC, 12)} Time = 1.2340.")
    assert "sim_error" in first and "sim_error" not in other
    assert inertia == f"MuJoCo: {worded(warning.mjWARN_INERTIA, 7, '1.2360')}"
    assert other.startswith("MuJoCo: Unknown warning type Time = 2.0000. (repeats")


def test_a_mujoco_warning_during_a_trial_names_the_object_simulated(monkeypatch, caplog):
    from grasprefine import _mujoco

    monkeypatch.setattr(_mujoco, "_warned", set())
    sim = GraspSimulator("box:0.04x0.04x0.04")
    grasp = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.07))

    def blow_up(data):
        data.qvel[sim.ids.object_qvel] = 1e12

    with caplog.at_level("DEBUG", logger="grasprefine.mujoco"):
        trial = sim.execute(grasp, Perturbation(), observer=blow_up)
        _mujoco._log_warning("Unknown warning type Time = 9.0000.")  # raised outside a simulation: names none
    assert trial.sim_error is not None
    messages = [r.getMessage() for r in caplog.records if r.name == "grasprefine.mujoco"]
    assert messages[0].startswith("MuJoCo (object 'box:0.04x0.04x0.04'): Nan, Inf or huge value"), messages
    assert messages[-1].startswith("MuJoCo: Unknown warning type Time = 9.0000."), messages


def test_an_instability_in_the_hold_is_named_even_when_the_object_was_lost_in_the_lift():
    sim = GraspSimulator("box:0.04x0.04x0.04")
    miss = sim.to_world(rect_at(sim, 0.10, 0.0, 0.0, 0.07))  # 10 cm away: nothing is lifted
    heights = []

    def blow_up_in_the_hold(data):
        heights.append(float(data.ctrl[2]))  # the height servo's target: rising in the lift, still in the hold
        if len(heights) > 2 and heights[-1] == heights[-2] > min(heights) + 0.05:  # lifted, now still
            data.qvel[sim.ids.object_qvel] = 1e12

    trial = sim.execute(miss, Perturbation(), observer=blow_up_in_the_hold)
    assert trial.sim_error is not None and trial.sim_error.startswith("physics unstable in the hold (MuJoCo")


def test_an_instability_in_the_shake_is_named_as_the_shake_s():
    # The realistic world's unstable trials come while a slipping object spins in the hand during the shake
    # (docs/simulator.md); here the shake's first tug is followed by an absurd object velocity.
    sim = GraspSimulator("box:0.04x0.04x0.04", SimConfig(world="realistic"))
    world = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.07))

    def blow_up_when_tugged(data):
        if data.xfrc_applied[sim.ids.object_body, :3].any():
            data.qvel[sim.ids.object_qvel] = 1e12

    trial = sim.execute(world, Perturbation(), observer=blow_up_when_tugged)
    assert trial.sim_error is not None and trial.sim_error.startswith("physics unstable in the shake (MuJoCo")
    assert not trial.success and trial.score == -1.0 and trial.lost_in is None


def test_every_instability_warning_is_checked_per_trial():
    from grasprefine._mujoco import INSTABILITY_WARNINGS, mujoco

    every = {w for w in mujoco.mjtWarning.__members__.values() if w != mujoco.mjtWarning.mjNWARNING}
    assert set(INSTABILITY_WARNINGS) == every


URDFS_18_TOP = GraspRect(316.9884376031141, 217.47265936104722, -0.07868796492671493, 42.0)
"""urdfs:18's first labeller candidate: across a 0.1 kg piece of it, held at the default 20 N."""


def test_more_grip_force_holds_a_light_object_at_a_fine_enough_step_and_the_default_step_is_not_one():
    # Physics: squeezing harder never drops a 0.1 kg object the pads already hold. At a 1 ms step the sweep
    # holds it at every force; at the default 2 ms the jaws chatter at 40 N and it creeps out during the hold
    # (docs/benchmarks.md, "Grip force against the timestep").
    def held(force: float, step: float) -> bool:
        config = SimConfig(gripper=GripperConfig(grip_force=force), physics=PhysicsConfig(timestep=step))
        return GraspSimulator("urdfs:18", config).evaluate(URDFS_18_TOP, trials=3, seed=0).success

    assert all(held(force, 0.001) for force in (10.0, 20.0, 40.0))
    assert held(20.0, 0.002) and not held(40.0, 0.002)


def test_in_the_realistic_world_more_grip_force_holds_more_and_loses_later():
    # A 0.3 kg cube (2.9 N) at μ 0.5 (± the trials' 10 %): the pads' friction 2·μ·F must carry its weight to lift
    # it (F ≥ 2.9 N) and twice its weight through the shake's first tug (F ≥ 5.9 N). So 3 N is at the edge of the
    # lift, 5 N lifts, holds and carries it but loses it in the shake, and from 10 N to the RG2's 40 N it is held
    # throughout: at the 2 ms step, the finger drive's inertia keeps the squeeze from chattering.
    def trials(force: float):
        config = SimConfig(world="realistic", gripper=GripperConfig(grip_force=force))
        sim = GraspSimulator("box:0.067x0.067x0.067", config)
        assert sim.object_material.mass_kg == pytest.approx(1000.0 * 0.067**3)
        return sim.evaluate(rect_at(sim, 0.0, 0.0, 0.0, 0.09), trials=3, seed=0).trials

    assert any(t.lost_in == "lift" for t in trials(3.0))
    assert [t.lost_in for t in trials(5.0)] == ["shake"] * 3
    for force in (10.0, 20.0, 40.0):
        assert all(t.success and t.outcome is Outcome.LIFTED_STABLE for t in trials(force))
