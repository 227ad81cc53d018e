"""The robot registry, UR5 kinematics against published values, inverse kinematics round trips, and grasp export."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from grasprefine.fidelity.export import export_grasps
from grasprefine.geometry import matrix_to_quaternion, quat_geodesic_angle
from grasprefine.pipeline import RunConfig
from grasprefine.robots import ROBOTS, get_robot
from grasprefine.robots.base import CARRY
from grasprefine.robots.ur5 import (
    HOME_JOINTS,
    chain_solutions,
    flange_target,
    forward_kinematics,
    inverse_kinematics,
    nearest_solution,
    solve_branches,
    top_down_grasp_pose,
)
from grasprefine.sim import SimConfig, make_engine
from grasprefine.sim.config import ArmMount
from grasprefine.types import SimulationError


def test_the_configured_robot_must_be_registered():
    assert set(ROBOTS) == {"floating", "ur5"}
    assert all(name == robot.name for name, robot in ROBOTS.items())
    with pytest.raises(ValueError, match="robot must be one of 'floating', 'ur5', got 'kuka'"):
        get_robot("kuka")
    with pytest.raises(ValueError, match="robot must be one of 'floating', 'ur5', got 'kuka'"):
        RunConfig(sim=SimConfig(robot="kuka"))  # a run's settings are checked when they are made
    with pytest.raises(SimulationError, match="robot must be one of 'floating', 'ur5', got 'kuka'"):
        make_engine("box:0.04x0.04x0.04", SimConfig(robot="kuka"))  # the scene cannot be built


def test_floating_driver_takes_the_pose_itself():
    driver = ROBOTS["floating"].driver(SimConfig())
    pose = np.array([0.01, 0.02, 0.3, 0.4])
    assert driver.joints(pose) == pytest.approx(pose)
    down, lifted = pose - np.array([0.0, 0.0, 0.2, 0.0]), pose + np.array([0.0, 0.0, 0.1, 0.0])
    motion = driver.plan(pose, down, lifted, (4, 2), lifted[None])
    assert motion.start == pytest.approx(pose) and motion.carry == pytest.approx(lifted[None])
    assert motion.descent.shape == (4, 4) and motion.descent[-1] == pytest.approx(down)
    assert motion.descent[0][2] == pytest.approx(0.25)  # the start itself is left out
    assert motion.lift.shape == (2, 4) and motion.lift[0][2] == pytest.approx(0.25)


def test_the_ur5_plan_follows_the_straight_moves_and_the_carry_at_its_fingertips():
    config = SimConfig(robot="ur5")
    driver = ROBOTS["ur5"].driver(config)
    approach, at_grasp = np.array([0.05, 0.02, 0.15, 2.9]), np.array([0.05, 0.02, 0.02, 2.9])
    lifted = at_grasp + np.array([0.0, 0.0, 0.1, 0.0])
    carry = lifted + np.c_[np.linspace(0.0, 0.3, 95), np.zeros((95, 3))]
    motion = driver.plan(approach, at_grasp, lifted, (13, 50), carry)
    assert motion.descent.shape == (13, 6) and motion.lift.shape == (50, 6) and motion.carry.shape == (95, 6)

    def fingertips(joints):
        flange = config.mount.base_pose() @ forward_kinematics(joints)
        return (flange @ np.array([0.0, 0.0, config.mount.tcp_offset, 1.0]))[..., :3]

    assert fingertips(motion.start) == pytest.approx(approach[:3], abs=1e-9)
    assert fingertips(motion.lift[-1]) == pytest.approx(lifted[:3], abs=1e-9)  # knots are exact, between them close
    assert fingertips(motion.carry[-1]) == pytest.approx(carry[-1, :3], abs=1e-9)
    off_line = np.linalg.norm(fingertips(motion.descent)[:, :2] - at_grasp[:2], axis=1)
    assert off_line.max() < 5e-4  # within half a millimetre of the vertical between the IK knots
    steps = np.abs(np.diff(np.vstack([motion.start, motion.descent, motion.lift, motion.carry]), axis=0))
    assert steps.max() < 0.05  # unwrapped: no joint jumps by a turn (yaw 2.9 rad is near the wrap)
    assert driver.plan(approach, at_grasp, lifted, (13, 50), carry + np.array([0.0, 1.5, 0.0, 0.0])) == CARRY


def test_a_chain_of_solutions_turns_a_joint_past_a_half_turn_without_jumping_a_full_one():
    mount = SimConfig(robot="ur5").mount
    yaws = np.linspace(-0.3, 3.3, 91)  # the chain's last joint turns from −0.04 through −π to −3.64 rad
    poses = top_down_grasp_pose(np.tile([0.05, 0.02, 0.05], (len(yaws), 1)), yaws)
    joints, valid = solve_branches(flange_target(poses, mount))
    chain = chain_solutions(joints, valid)
    assert chain.shape == (91, 6) and chain[-1, 5] < -math.pi < chain[0, 5]
    assert np.abs(np.diff(chain, axis=0)).max() < 0.05  # no joint jumps by a turn
    assert chain[-1, 5] - chain[0, 5] == pytest.approx(-(yaws[-1] - yaws[0]), abs=1e-9)  # the wrist follows the yaw
    assert forward_kinematics(chain) == pytest.approx(flange_target(poses, mount), abs=1e-9)
    assert chain[0] == pytest.approx(nearest_solution(joints[0][valid[0]]))
    unreachable = top_down_grasp_pose(np.array([0.0, 1.5, 0.05]), 0.0)[None]
    for path, first_missing in (([poses[:2], unreachable, poses[2:4], unreachable], 2), ([unreachable, poses], 0)):
        joints, valid = solve_branches(flange_target(np.concatenate(path), mount))
        assert chain_solutions(joints, valid) == first_missing


def test_ik_choice_is_the_solution_nearest_home():
    solutions = inverse_kinematics(forward_kinematics(HOME_JOINTS))
    assert len(solutions) > 1
    assert nearest_solution(solutions) == pytest.approx(np.angle(np.exp(1j * HOME_JOINTS)), abs=1e-9)
    other = max(solutions, key=lambda q: float(np.abs(q - HOME_JOINTS).sum()))
    assert nearest_solution(solutions, other) == pytest.approx(other)


def test_ur5_driver_reaches_the_commanded_fingertip_pose():
    config = SimConfig(robot="ur5")
    driver = ROBOTS["ur5"].driver(config)
    pose = np.array([0.05, 0.02, 0.02, 0.4])
    joints = driver.joints(pose)
    flange = config.mount.base_pose() @ forward_kinematics(joints)
    fingertips = flange @ np.array([0.0, 0.0, config.mount.tcp_offset, 1.0])
    assert fingertips[:3] == pytest.approx(pose[:3], abs=1e-6)
    assert driver.joints(np.array([0.0, 1.2, 0.02, 0.0])) is None  # out of reach


def test_forward_kinematics_at_zero_matches_the_published_ur5_pose():
    pose = forward_kinematics(np.zeros(6))
    # Standard-DH UR5 at all joints zero: flange at (a2 + a3, −(d4 + d6), d1 − d5).
    assert pose[:3, 3] == pytest.approx([-0.81725, -0.19145, -0.005491], abs=1e-3)
    assert pose[:3, :3] == pytest.approx(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]), abs=1e-9)


def test_base_joint_turns_the_whole_arm():
    pose = forward_kinematics(np.array([math.pi / 2, 0, 0, 0, 0, 0]))
    assert pose[:3, 3] == pytest.approx([0.19145, -0.81725, -0.005491], abs=1e-3)


def test_inverse_kinematics_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(100):
        joints = rng.uniform(-math.pi, math.pi, 6)
        target = forward_kinematics(joints)
        solutions = inverse_kinematics(target)
        assert solutions
        for solution in solutions:
            reached = forward_kinematics(solution)
            assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3
            angle = quat_geodesic_angle(matrix_to_quaternion(reached), matrix_to_quaternion(target))
            assert math.degrees(angle) < 0.5


def test_grasps_on_the_table_are_reachable_and_far_ones_are_not():
    mount = ArmMount()
    near = flange_target(top_down_grasp_pose(np.array([0.05, 0.02, 0.02]), 0.4), mount)
    far = flange_target(top_down_grasp_pose(np.array([0.0, 1.2, 0.02]), 0.0), mount)
    assert inverse_kinematics(near)
    assert inverse_kinematics(far) == []


def test_quaternion_of_known_rotations():
    assert matrix_to_quaternion(np.eye(3)) == pytest.approx([1, 0, 0, 0])
    half_turn_about_x = np.diag([1.0, -1.0, -1.0])
    assert matrix_to_quaternion(half_turn_about_x) == pytest.approx([0, 1, 0, 0])


def test_export_in_world_and_robot_frames(small_run):
    world = export_grasps(small_run, "world")
    robot = export_grasps(small_run, "robot")
    assert world and len(world) == len(robot)
    base = ArmMount().base_pose()
    for w, r in zip(world, robot, strict=True):
        assert np.linalg.norm(w["quaternion_wxyz"]) == pytest.approx(1.0)
        assert 0.0 < w["opening_m"] <= 0.11
        assert (base @ np.append(r["position"], 1.0))[:3] == pytest.approx(w["position"], abs=1e-9)
        assert r["reachable"] and len(r["joints_rad"]) == 6
        flange = forward_kinematics(np.array(r["joints_rad"]))
        assert flange[:3, 3] == pytest.approx(r["flange"]["position"], abs=1e-6)
    json.dumps(robot)  # plain JSON
    with pytest.raises(ValueError, match="frame"):
        export_grasps(small_run, "camera")


def test_export_writes_the_verified_grasps_and_says_what_it_left_out(small_run, tmp_path):
    import shutil
    import sqlite3

    from typer.testing import CliRunner

    from grasprefine.cli import app

    runner = CliRunner()
    every = export_grasps(small_run, "world")
    assert [e["verified_success"] for e in every] == [True]  # the small run's one refinement is verified
    path = tmp_path / "all" / "grasps_world.json"
    result = runner.invoke(app, ["export", str(small_run), "--out", str(path.parent)])
    assert result.exit_code == 0, result.output
    assert result.output.splitlines() == [f"1 grasp(s) with a verified success in the world frame: {path}"]
    assert json.loads(path.read_text()) == every
    failed = tmp_path / "failed"  # the same run, as if its refinement had not been verified
    shutil.copytree(small_run, failed)
    with sqlite3.connect(failed / "results.sqlite") as db:
        db.execute("UPDATE refinements SET verified_success = 0")
    db.close()
    result = runner.invoke(app, ["export", str(failed)])
    assert result.exit_code == 0, result.output
    left_out = "1 refinement(s) without a verified success left out (--include-unverified keeps them)"
    assert result.output.splitlines()[1:] == [left_out]
    assert json.loads((failed / "grasps_world.json").read_text()) == []
    result = runner.invoke(app, ["export", str(failed), "--include-unverified", "--json"])
    payload = json.loads(result.stdout)
    assert (payload["grasps"], payload["unverified"], payload["left_out"]) == (1, 1, 0)
    written = json.loads((failed / "grasps_world.json").read_text())
    assert [e["verified_success"] for e in written] == [False] and written[0]["rect"] == every[0]["rect"]


def test_export_uses_the_runs_own_ur5_mount(small_run, tmp_path):
    import shutil
    import sqlite3

    folder = tmp_path / "moved_arm"
    shutil.copytree(small_run, folder)
    config = json.loads((folder / "config.json").read_text())
    config["sim"]["mount"] = {"base_position": [0.5, 0.1, 0.0], "base_yaw": 0.0, "tcp_offset": 0.12}
    (folder / "config.json").write_text(json.dumps(config, indent=2))
    with sqlite3.connect(folder / "results.sqlite") as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'config'", (json.dumps(config, sort_keys=True),))
    db.close()
    world = export_grasps(folder, "world")
    robot = export_grasps(folder, "robot")
    assert world and len(robot) == len(world)
    for w, r in zip(world, robot, strict=True):  # base yaw 0: the base frame is the world frame moved to the base
        assert r["position"] == pytest.approx(np.subtract(w["position"], [0.5, 0.1, 0.0]), abs=1e-9)
    default = export_grasps(small_run, "robot")
    moved = [np.linalg.norm(np.subtract(a["position"], b["position"])) for a, b in zip(robot, default, strict=True)]
    assert min(moved) > 0.1


@pytest.fixture(scope="module")
def ur5_cube():
    from grasprefine.sim import GraspSimulator, SimConfig

    return GraspSimulator("box:0.04x0.04x0.04", SimConfig(robot="ur5"))


def test_each_robot_places_the_hand_with_its_own_joints(ur5_cube, cube_sim):
    assert len(ur5_cube.ids.pose_qpos) == 6 and len(cube_sim.ids.pose_qpos) == 4
    # The touch sensor counts contacts of the robot's whole subtree: the arm's base and links are part of it.
    from grasprefine._mujoco import mujoco
    from grasprefine.sim.scene import TOUCH_SENSOR

    for sim, root in ((ur5_cube, "ur5_base"), (cube_sim, "gripper")):
        sensor = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SENSOR, TOUCH_SENSOR)
        assert sim.model.sensor_objid[sensor] == mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, root)
        assert sim.model.sensor_objtype[sensor] == mujoco.mjtObj.mjOBJ_XBODY  # the body's subtree


def test_mujoco_arm_is_the_dh_arm(ur5_cube):
    from grasprefine._mujoco import mujoco

    data = mujoco.MjData(ur5_cube.model)
    joints = np.array([0.3, -1.2, 1.1, -1.4, -1.5, 0.4])
    data.qpos[ur5_cube.ids.pose_qpos] = joints
    mujoco.mj_forward(ur5_cube.model, data)
    hand = mujoco.mj_name2id(ur5_cube.model, mujoco.mjtObj.mjOBJ_BODY, "gripper")
    mount = ur5_cube.config.mount
    expected = mount.base_pose() @ forward_kinematics(joints) @ np.array([0, 0, mount.tcp_offset, 1.0])
    assert np.linalg.norm(data.xpos[hand] - expected[:3]) < 1e-6


def test_centred_cube_grasp_succeeds_with_the_ur5_as_with_the_floating_gripper(ur5_cube, cube_sim):
    from helpers import rect_at

    rect = rect_at(ur5_cube, 0.0, 0.0, 0.0, 0.07)
    arm = ur5_cube.evaluate(rect, trials=3, seed=0)
    floating = cube_sim.evaluate(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07), trials=3, seed=0)
    assert arm.success and floating.success
    assert all(t.rotation_deg < 5.0 and t.score > 0.97 and t.sim_error is None for t in arm.trials)
    miss = ur5_cube.evaluate(rect_at(ur5_cube, 0.10, 0.0, 0.0, 0.07), trials=1, seed=0)
    assert miss.trials[0].score == -1.0 and not miss.trials[0].touched


def test_out_of_reach_grasp_is_reported_unreachable():
    from grasprefine.sim import CameraConfig, GraspSimulator, SimConfig
    from grasprefine.types import GraspRect

    # A camera 1.2 m up sees the table's far corner, about 1.1 m from the arm's base.
    sim = GraspSimulator("box:0.04x0.04x0.04", SimConfig(robot="ur5", camera=CameraConfig(height_m=1.2)))
    result = sim.evaluate(GraspRect(5, 5, 0, 40), trials=2, seed=0)
    for trial in result.trials:
        assert trial.sim_error is not None and trial.sim_error.startswith("unreachable")
        assert not trial.success and trial.score == -1.0
