"""Simulation profiles: ``ideal`` keeps the original settings (its digests; its results: test_golden),
``realistic`` uses sourced materials."""

from __future__ import annotations

import json

import pytest

from grasprefine.pipeline.config import load_config
from grasprefine.sim import GraspSimulator, GripperConfig, SimConfig
from grasprefine.sim.profiles import DEFAULT_PROFILE, PROFILES
from grasprefine.types import GraspRect


def test_profiles_are_ideal_and_realistic_and_ideal_is_the_default():
    assert set(PROFILES) == {"ideal", "realistic"}
    assert DEFAULT_PROFILE == "ideal" and SimConfig().settings is PROFILES["ideal"]
    with pytest.raises(ValueError, match="profile must be one of"):
        SimConfig(profile="lenient")


def test_ideal_digests_are_those_made_before_profiles_existed():
    assert SimConfig().digest == "5b530def09baa740"
    assert SimConfig(gripper=GripperConfig(grip_force=5.0)).digest == "77c8e00bbb740f32"
    assert SimConfig(profile="realistic").digest not in {SimConfig().digest, "5b530def09baa740"}


def test_profile_is_chosen_in_a_run_config(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('[sim]\nprofile = "realistic"\n\n[sim.gripper]\ngrip_force = 30.0\n')
    config = load_config(path)
    assert config.sim.settings.name == "realistic" and config.sim.gripper.grip_force == 30.0


@pytest.mark.parametrize(("profile", "density", "friction"), [("ideal", 500.0, 1.0), ("realistic", 1000.0, 0.5)])
def test_profile_materials_reach_the_model(profile, density, friction):
    sim = GraspSimulator("box:0.04x0.04x0.04", SimConfig(profile=profile))
    material = sim.material_dict()
    assert material["profile"] == profile
    assert material["mass_kg"] == pytest.approx(density * 0.04**3)
    assert material["friction"] == friction
    assert sim.model.body_mass[sim.ids.object_body] == pytest.approx(density * 0.04**3)
    json.dumps(material)


def test_realistic_results_are_deterministic():
    rect = GraspRect(320, 240, 0, 80)
    first = GraspSimulator("urdfs:1", SimConfig(profile="realistic"))
    second = GraspSimulator("urdfs:1", SimConfig(profile="realistic"))
    assert json.dumps(first.evaluate(rect, seed=2).to_dict()) == json.dumps(second.evaluate(rect, seed=2).to_dict())
