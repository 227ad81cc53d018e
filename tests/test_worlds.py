"""Simulation worlds: ``paper`` keeps the original settings (its digests; its results: test_golden),
``realistic`` uses sourced materials and carries and shakes what it lifts (test_carry)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from grasprefine.pipeline.config import RunConfig, load_config
from grasprefine.sim import GraspSimulator, GripperConfig, PhysicsConfig, SimConfig
from grasprefine.sim.config import SceneConfig
from grasprefine.sim.worlds import DEFAULT_WORLD, WORLDS
from grasprefine.types import GraspRect


def test_worlds_are_paper_and_realistic_and_paper_is_the_default():
    assert set(WORLDS) == {"paper", "realistic"}
    assert DEFAULT_WORLD == "paper" and SimConfig().settings is WORLDS["paper"]
    with pytest.raises(ValueError, match="world must be one of"):
        SimConfig(world="lenient")


def test_paper_digests_are_those_made_before_worlds_existed():
    assert SimConfig().digest == "5b530def09baa740"
    assert SimConfig(gripper=GripperConfig(grip_force=5.0)).digest == "77c8e00bbb740f32"
    assert SimConfig(world="realistic").digest not in {SimConfig().digest, "5b530def09baa740"}


def test_the_friction_stiffness_is_the_worlds_unless_set_and_a_written_value_is_the_same_setting(tmp_path):
    assert SimConfig().impratio == 10.0 and SimConfig(world="realistic").impratio == 100.0
    explicit = SimConfig(world="realistic", physics=PhysicsConfig(impratio=30.0))
    assert explicit.impratio == 30.0
    assert GraspSimulator("box:0.04x0.04x0.04", explicit).model.opt.impratio == 30.0
    assert GraspSimulator("box:0.04x0.04x0.04", SimConfig(world="realistic")).model.opt.impratio == 100.0
    # Runs saved before the world decided it wrote the paper world's 10 out: the same setting, the same digest.
    assert SimConfig(physics=PhysicsConfig(impratio=10.0)).to_dict() == SimConfig().to_dict()
    assert SimConfig(physics=PhysicsConfig(impratio=10.0)).digest == SimConfig().digest
    assert RunConfig().to_dict()["sim"]["physics"]["impratio"] == 10.0
    path = tmp_path / "run.toml"
    path.write_text("[sim.physics]\nimpratio = 30\n")
    assert load_config(path).sim.impratio == 30.0
    with pytest.raises(ValueError, match="impratio must be positive"):
        PhysicsConfig(impratio=0.0)


def test_the_drop_pose_is_the_worlds_unless_set():
    realistic = SimConfig(world="realistic")
    as_loaded = SimConfig(world="realistic", scene=SceneConfig(drop_pose="as_loaded"))
    assert SimConfig().drop_pose == "as_loaded" and realistic.drop_pose == "most_stable"
    # The world's own value written out is the same setting; another one is another simulation.
    assert SimConfig(world="realistic", scene=SceneConfig(drop_pose="most_stable")).digest == realistic.digest
    assert as_loaded.digest != realistic.digest
    # A 6 × 4 × 5 cm box lies on its largest face in the realistic world, and stands as loaded when told to.
    lying = GraspSimulator("box:0.06x0.04x0.05", realistic)
    standing = GraspSimulator("box:0.06x0.04x0.05", as_loaded)
    assert lying.settle.position[2] == pytest.approx(0.02, abs=1e-3)  # body origin at the centre: 4 cm high
    assert standing.settle.position[2] == pytest.approx(0.025, abs=1e-3)  # 5 cm high
    assert standing.settle.quaternion[0] == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="drop_pose must be one of as_loaded, most_stable"):
        SceneConfig(drop_pose="upside_down")


def test_the_world_is_chosen_in_a_run_config(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('[sim]\nworld = "realistic"\n\n[sim.gripper]\ngrip_force = 30.0\n')
    config = load_config(path)
    assert config.sim.settings.name == "realistic" and config.sim.gripper.grip_force == 30.0


@pytest.mark.parametrize(
    ("toml", "world", "world_set", "objective"),
    [
        ("", None, "realistic", "robust"),  # a command simulates in the realistic world, judged by robust success
        ("", "paper", "paper", "paper"),  # --world paper: the paper's experiment, by its objective
        ('[sim]\nworld = "paper"\n', None, "paper", "paper"),  # the file's world, and its objective
        ('[sim]\nworld = "paper"\n', "realistic", "realistic", "robust"),  # --world wins over the file
        ('objective = "paper"\n', None, "realistic", "paper"),  # an objective asked for is kept in any world
        ('[sim]\nprofile = "ideal"\n', None, "paper", "paper"),  # a world under its old name and value
    ],
)
def test_a_commands_run_is_in_the_realistic_world_unless_told_and_judged_by_its_worlds_objective(
    tmp_path, toml, world, world_set, objective
):
    from grasprefine.pipeline import command_config

    path = tmp_path / "run.toml"
    path.write_text(toml)
    config = command_config(path, world)
    assert (config.sim.world, config.objective) == (world_set, objective)
    if not toml:
        assert command_config(None, world) == config  # no file: the same as an empty one
    # The library's own defaults stay the paper's, so stored runs and digests keep their meaning.
    assert (RunConfig().sim.world, RunConfig().objective) == ("paper", "paper")
    assert load_config(None).sim.world == "paper" and load_config(None).objective == "paper"


def test_a_run_that_sets_no_budget_or_refiners_gets_its_objectives(tmp_path):
    from grasprefine.objectives import PaperObjective, RobustConfig, RobustObjective
    from grasprefine.pipeline import command_config

    assert (PaperObjective.default_budget, RobustObjective.default_budget) == (9000, 1000)
    assert RunConfig().budget == 9000  # the paper's DQN budget, as every recorded paper-world run used
    assert RunConfig(objective="robust").budget == 1000
    more = {"robust": dataclasses.replace(RobustConfig(), max_samples=600)}  # an estimate and its confirmation: 1200
    assert RunConfig(objective="robust", objective_settings=more).budget == 1200  # the default raised to what it needs
    assert (RunConfig().refiners, RunConfig(objective="robust").refiners) == (("dqn",), ("learned",))
    assert command_config(None).budget == 1000  # realistic world, robust objective
    assert command_config(None, "paper").budget == 9000
    path = tmp_path / "run.toml"
    path.write_text("budget = 250\n")
    assert command_config(path).budget == 250  # a budget set is kept, under either objective
    assert command_config(path, "paper", budget=40).budget == 40  # the option wins over the file
    with pytest.raises(ValueError, match=r"^budget 50: the robust objective needs at least 100 uncertainty samples"):
        RunConfig(objective="robust", budget=50)


def test_every_world_names_a_registered_objective():
    from grasprefine.objectives import OBJECTIVES

    assert all(world.objective in OBJECTIVES for world in WORLDS.values())


def test_a_world_s_objective_is_not_part_of_what_it_simulates():
    from grasprefine.learning.model import load_model, shipped_model_path

    assert (WORLDS["paper"].objective, WORLDS["realistic"].objective) == ("paper", "robust")
    # The shipped realistic model records its world's physics digest, which a world's objective does not enter.
    model = load_model(shipped_model_path("realistic", "robust"))
    assert model.settings_digest == SimConfig(world="realistic").digest


@pytest.mark.parametrize(("saved", "world"), [("ideal", "paper"), ("realistic", "realistic")])
def test_a_run_saved_with_a_profile_loads_in_its_world(tmp_path, saved, world):
    # Runs made before worlds had names saved `[sim] profile = "ideal"` (the paper world) or "realistic".
    path = tmp_path / "run.toml"
    path.write_text(f'[sim]\nprofile = "{saved}"\n')
    assert load_config(path).sim.world == world


@pytest.mark.parametrize(("world", "density", "friction"), [("paper", 500.0, 1.0), ("realistic", 1000.0, 0.5)])
def test_world_materials_reach_the_model(world, density, friction):
    sim = GraspSimulator("box:0.04x0.04x0.04", SimConfig(world=world))
    material = sim.material_dict()
    assert material["world"] == world
    assert material["mass_kg"] == pytest.approx(density * 0.04**3)
    assert material["friction"] == friction
    assert sim.model.body_mass[sim.ids.object_body] == pytest.approx(density * 0.04**3)
    json.dumps(material)


def test_realistic_results_are_deterministic():
    rect = GraspRect(320, 240, 0, 80)
    first = GraspSimulator("urdfs:1", SimConfig(world="realistic"))
    second = GraspSimulator("urdfs:1", SimConfig(world="realistic"))
    assert json.dumps(first.evaluate(rect, seed=2).to_dict()) == json.dumps(second.evaluate(rect, seed=2).to_dict())
