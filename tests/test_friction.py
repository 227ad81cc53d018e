"""Contact friction against known answers: the friction a contact uses is the object's under ``realistic``.

Holding force: two pads squeezing with F newtons each hold an object against a pull along the pads of up to
2·μ·F (Coulomb). Sliding on the table: a horizontal push moves a resting object once it exceeds μ·m·g.
Torsion: a ball held at two points spins once a torque about the closing axis exceeds 2·γ·F (γ the torsional
friction, metres), and below that it barely turns.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import rect_at

from grasprefine._mujoco import mujoco
from grasprefine.objects import MaterialDefaults, ObjectConfig
from grasprefine.sim import GraspSimulator, GripperConfig, Perturbation, PhysicsConfig, SimConfig

GRIP = 10.0
"""Grip force per finger in the holding tests, newtons."""
SLIP_SPEED = 0.01
"""The object slides once its speed relative to the pads (or the table) exceeds this, m/s. MuJoCo's soft
friction lets a loaded contact creep at well under 1 mm/s (measured: 0.1–16 mm of creep before slip, growing
as the load is ramped more slowly); a real slip accelerates past this within a millisecond."""


def _simulator(world: str, friction: float, gravity: float = -9.81) -> GraspSimulator:
    config = SimConfig(world=world, physics=PhysicsConfig(gravity=gravity), gripper=GripperConfig(grip_force=GRIP))
    materials = replace(MaterialDefaults.household(), friction=friction)
    return GraspSimulator("box:0.04x0.04x0.04", config, ObjectConfig(materials=materials))


def _holding_force(sim: GraspSimulator, rate: float = 2.0) -> float:
    """Upward force on the held object (newtons), ramped at ``rate`` N/s, at which it slides between the pads."""
    data = sim.grip(sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.06)))
    model, body = sim._runner.model, sim.ids.object_body
    finger = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "finger_left")
    dt = model.opt.timestep
    previous = data.xpos[body][2] - data.xpos[finger][2]
    for step in range(1, math.ceil(10 * GRIP / (rate * dt))):
        data.xfrc_applied[body, 2] = rate * dt * step
        mujoco.mj_step(model, data)
        relative = data.xpos[body][2] - data.xpos[finger][2]
        if (relative - previous) / dt > SLIP_SPEED:
            return float(data.xfrc_applied[body, 2])
        previous = relative
    return math.inf


def _sliding_force(sim: GraspSimulator, rate: float = 0.5) -> float:
    """Horizontal force at the resting object's centre of mass (newtons), ramped at ``rate`` N/s, at which it
    slides on the table (the gripper parked above)."""
    model = sim.model
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, sim._settled_state, mujoco.mjtState.mjSTATE_INTEGRATION)
    body, dt = sim.ids.object_body, model.opt.timestep
    for step in range(1, math.ceil(5.0 / (rate * dt))):
        data.xfrc_applied[body, 0] = rate * dt * step
        mujoco.mj_step(model, data)
        if data.qvel[sim.ids.object_qvel][0] > SLIP_SPEED:
            return float(data.xfrc_applied[body, 0])
    return math.inf


def test_holding_force_is_twice_the_object_friction_times_the_grip_and_halves_with_it():
    # Gravity off: the pull alone loads the pads. Expected 2·μ·F = 10 N and 5 N (measured 10.14 N and 5.08 N).
    full = _holding_force(_simulator("realistic", 0.5, gravity=0.0))
    half = _holding_force(_simulator("realistic", 0.25, gravity=0.0))
    assert full == pytest.approx(2 * 0.5 * GRIP, rel=0.05)
    assert half == pytest.approx(2 * 0.25 * GRIP, rel=0.05)
    assert half / full == pytest.approx(0.5, rel=0.05)


def test_paper_world_keeps_the_larger_of_two_frictions_so_the_object_friction_does_not_matter():
    # Pads at 1.0 dominate MuJoCo's larger-of-two rule: 2 · 1.0 · 10 N whatever the object's own μ says.
    for friction in (0.5, 0.25):
        sim = _simulator("paper", friction, gravity=0.0)
        assert sim.object_material.friction == 1.0
        assert _holding_force(sim) == pytest.approx(2 * 1.0 * GRIP, rel=0.05)


def test_object_slides_on_the_table_at_its_friction_times_its_weight():
    # 64 g cube (1000 kg/m³): μ·m·g = 0.314 N at μ 0.5, 0.157 N at μ 0.25. Pushed at its centre of mass 2 cm up
    # it slides before it tips (tipping needs a push of m·g·(2 cm / 2 cm) = 0.63 N).
    forces = []
    for friction in (0.5, 0.25):
        sim = _simulator("realistic", friction)
        weight = sim.object_material.mass_kg * 9.81
        forces.append(_sliding_force(sim))
        assert forces[-1] == pytest.approx(friction * weight, rel=0.1)
    assert forces[1] / forces[0] == pytest.approx(0.5, rel=0.1)


URDF = """<?xml version="1.0"?>
<robot name="block">
  <link name="base">
    <contact><lateral_friction value="0.37"/><spinning_friction value="0.002"/>
      <rolling_friction value="0.0003"/></contact>
    <inertial><mass value="0.123"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><geometry><box size="0.05 0.03 0.02"/></geometry></collision>
  </link>
</robot>
"""


def test_urdf_mass_and_friction_arrive_in_the_mujoco_model_and_in_its_contacts(tmp_path: Path):
    path = tmp_path / "block.urdf"
    path.write_text(URDF)
    sim = GraspSimulator(str(path), SimConfig(world="realistic"))
    model, ids = sim.model, sim.ids
    assert model.body_mass[ids.object_body] == pytest.approx(0.123)
    for geom in ids.object_geoms:
        assert model.geom_friction[geom] == pytest.approx([0.37, 0.002, 0.0003])
        assert model.geom_priority[geom] > model.geom_priority[ids.pad_geoms[0]]
    # The resting object's table contacts use its friction (tangential, tangential, torsional, rolling, rolling).
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, sim._settled_state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    frictions = [data.contact.friction[i] for i in range(data.ncon)]
    assert frictions
    for friction in frictions:
        assert friction == pytest.approx([0.37, 0.37, 0.002, 0.0003, 0.0003])
    material = sim.material_dict()
    assert material["mass_kg"] == pytest.approx(0.123) and material["friction"] == pytest.approx(0.37)
    assert material["sources"]["friction"] == f"urdf: {path}"


def test_trial_friction_factor_scales_the_object_geoms_only_under_object_friction_and_is_restored(cube_sim):
    sim = GraspSimulator("box:0.04x0.04x0.04", SimConfig(world="realistic"))
    model, ids = sim.model, sim.ids
    pad_before = model.geom_friction[list(ids.pad_geoms), 0].copy()
    object_before = model.geom_friction[ids.object_geoms, 0].copy()
    world = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.06))
    sim.grip(world, Perturbation(friction_scale=0.5))
    assert np.array_equal(model.geom_friction[ids.object_geoms, 0], object_before * 0.5)
    assert np.array_equal(model.geom_friction[list(ids.pad_geoms), 0], pad_before)
    sim.execute(world, Perturbation(friction_scale=0.8))
    assert np.array_equal(model.geom_friction[ids.object_geoms, 0], object_before)
    # Under the paper world's larger-of-two rule the pads are scaled with the object, as before.
    cube_world = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.06))
    cube_sim.grip(cube_world, Perturbation(friction_scale=0.5))
    assert np.array_equal(cube_sim.model.geom_friction[list(cube_sim.ids.pad_geoms), 0], [0.5, 0.5])
    cube_sim.execute(cube_world, Perturbation())
    assert np.array_equal(cube_sim.model.geom_friction[list(cube_sim.ids.pad_geoms), 0], [1.0, 1.0])


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_both_engines_lift_a_heavy_cube_only_when_its_own_friction_holds_its_weight(engine):
    # 1.37 kg cube (13.5 N), 10 N per pad: μ 1 gives 20 N of friction and lifts it; μ 0.5 gives 10 N and does not.
    # Carried at 1.2 m/s² (1.6 N more, sideways) the μ 1 grip still holds; the shake's first tug, the cube's
    # weight again straight down (27 N in all), pulls it out.
    from grasprefine.sim import make_engine

    outcomes = {}
    for friction in (1.0, 0.5):
        materials = replace(MaterialDefaults.household(), friction=friction, density_kg_m3=4000.0)
        config = SimConfig(world="realistic", gripper=GripperConfig(grip_force=GRIP))
        sim = GraspSimulator("box:0.07x0.07x0.07", config, ObjectConfig(materials=materials))
        world = sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.1))
        runner = sim if engine == "mujoco" else make_engine(sim.object, replace(sim.config, engine=engine))
        outcomes[friction] = runner.execute(world, Perturbation()).lost_in
    assert outcomes == {1.0: "shake", 0.5: "lift"}


BALL_URDF = """<?xml version="1.0"?>
<robot name="ball">
  <link name="base">
    <contact><lateral_friction value="{friction}"/><spinning_friction value="{torsional}"/>
      <rolling_friction value="0.0001"/></contact>
    <inertial><mass value="0.1"/><inertia ixx="1.6e-5" ixy="0" ixz="0" iyy="1.6e-5" iyz="0" izz="1.6e-5"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
</robot>
"""
SLIP_SPIN = 1.0
"""The held ball slips once it turns about the closing axis faster than this, rad/s (creep stays below 0.1)."""


def _gripped_ball(
    tmp_path: Path, friction: float, torsional: float, impratio: float | None = None
) -> tuple[GraspSimulator, mujoco.MjData, np.ndarray]:
    """A 4 cm ball gripped at its centre in the realistic world with gravity off (at ``impratio``, None: the
    world's), its data, and the pads' closing axis (unit, world frame)."""
    path = tmp_path / f"ball-{friction}-{torsional}.urdf"
    path.write_text(BALL_URDF.format(friction=friction, torsional=torsional))
    physics = PhysicsConfig(gravity=0.0, impratio=impratio)
    config = SimConfig(world="realistic", physics=physics, gripper=GripperConfig(grip_force=GRIP))
    sim = GraspSimulator(str(path), config)
    data = sim.grip(sim.to_world(rect_at(sim, 0.0, 0.0, 0.0, 0.06)))
    left, right = sim.ids.pad_geoms
    axis = data.geom_xpos[right] - data.geom_xpos[left]
    return sim, data, axis / np.linalg.norm(axis)


def _turn_about(data, body: int, start: np.ndarray, axis: np.ndarray) -> float:
    """The body's rotation since orientation ``start`` about ``axis``, degrees."""
    inverse, turned, velocity = np.zeros(4), np.zeros(4), np.zeros(3)
    mujoco.mju_negQuat(inverse, start)
    mujoco.mju_mulQuat(turned, data.xquat[body], inverse)
    mujoco.mju_quat2Vel(velocity, turned, 1.0)
    return math.degrees(float(velocity @ axis))


def _slip_torque(tmp_path: Path, friction: float, torsional: float, rate: float = 0.05) -> float:
    """Torque about the closing axis (N·m), ramped at ``rate`` N·m/s, at which the held ball spins in the pads."""
    sim, data, axis = _gripped_ball(tmp_path, friction, torsional)
    model, body = sim._runner.model, sim.ids.object_body
    dt = model.opt.timestep
    for step in range(1, math.ceil(0.25 / (rate * dt))):  # to 2.5 × the largest limit tested
        data.xfrc_applied[body, 3:] = rate * dt * step * axis
        mujoco.mj_step(model, data)
        if abs(float(data.cvel[body][:3] @ axis)) > SLIP_SPIN:
            return rate * dt * step
    return math.inf


def test_a_ball_held_at_two_points_spins_once_the_torque_exceeds_twice_its_torsional_friction_times_the_grip(
    tmp_path: Path,
):
    # Each pad touches the ball at (nearly) one point, whose torsional friction γ (metres) bounds the torque about
    # the contact normal at γ·F: 2 · 0.005 m · 10 N = 0.1 N·m, and twice that at γ 0.01 m, whatever the sliding
    # μ. The icosphere's facet gives each pad a few contact points up to 3 mm apart, whose sliding friction adds
    # a little (measured 1.03 and 1.01 × 2γF at μ 0.5, 1.10 and 1.04 at μ 1.0).
    slips = {(f, t): _slip_torque(tmp_path, f, t) / (2 * t * GRIP) for f in (0.5, 1.0) for t in (0.005, 0.01)}
    assert all(0.95 < slip < 1.2 for slip in slips.values()), slips


def _turn_at_half_the_torsional_limit(tmp_path: Path, friction: float, impratio: float | None) -> float:
    """How far (degrees) the held ball turns about the closing axis in 1 s under half its torsional limit."""
    sim, data, axis = _gripped_ball(tmp_path, friction, 0.005, impratio)
    model, body = sim._runner.model, sim.ids.object_body
    start = data.xquat[body].copy()
    for _ in range(round(1.0 / model.opt.timestep)):
        data.xfrc_applied[body, 3:] = 0.5 * 2 * 0.005 * GRIP * axis
        mujoco.mj_step(model, data)
    return abs(_turn_about(data, body, start, axis))


@pytest.mark.parametrize("friction", [0.5, 1.0])
def test_below_its_torsional_limit_a_held_ball_barely_turns_in_the_realistic_world(tmp_path: Path, friction):
    # Half the torsional limit for 1 s. MuJoCo's soft friction creeps below the limit, and the elliptic cone's
    # torsional row creeps the more the larger μ / γ (its regularisation is that of the sliding rows times
    # (μ / γ)², 4·10⁴ m⁻² at μ 1 and γ 0.005 m). At MuJoCo's impratio 10 (the paper world's) the ball turns
    # 1.1° at μ 0.5 and 3.7° at μ 1.0: the in-hand pivot of off-centre grasps (benchmarks/torsional_creep.py).
    # At the realistic world's 100 it turns 0.13° and 0.40°.
    assert _turn_at_half_the_torsional_limit(tmp_path, friction, None) < 0.5
    assert _turn_at_half_the_torsional_limit(tmp_path, friction, 10.0) > 1.0
