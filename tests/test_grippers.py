"""Grippers from their datasheets, one setting choosing one: the RG2 (the default) and the Robotiq 2F-85."""

from __future__ import annotations

import dataclasses
import json

import pytest
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.evaluation import ObjectClass, evaluate_object
from grasprefine.grippers import GRIPPERS, GripperConfig, get_gripper
from grasprefine.sim import SimConfig, make_engine
from grasprefine.types import GraspRect, Outcome

ROBOTIQ = GRIPPERS["robotiq-2f85"].config
BETWEEN = "box:0.095x0.095x0.03"
"""95 mm wide every way: within the RG2's 110 mm opening, beyond the 2F-85's 85 mm."""


def test_every_gripper_is_registered_with_its_datasheet_settings():
    assert set(GRIPPERS) == {"rg2", "robotiq-2f85"}
    for name, gripper in GRIPPERS.items():
        assert gripper.name == gripper.config.model == name
        low, high = gripper.force_range
        assert low <= gripper.config.grip_force <= high and get_gripper(gripper.config) is gripper
    assert GRIPPERS["rg2"].config == GripperConfig()  # the default gripper is the defaults
    assert (ROBOTIQ.max_opening, GRIPPERS["robotiq-2f85"].force_range) == (0.085, (20.0, 235.0))
    assert SimConfig(gripper=ROBOTIQ).digest != SimConfig().digest  # its trials are cached apart


def test_grip_force_is_a_setting_within_each_grippers_datasheet_range():
    get_gripper(dataclasses.replace(ROBOTIQ, grip_force=235.0))  # the 2F-85's most
    with pytest.raises(ValueError, match="grip_force 250: outside the robotiq-2f85's datasheet range, 20–235 N"):
        get_gripper(dataclasses.replace(ROBOTIQ, grip_force=250.0))
    with pytest.raises(ValueError, match="rg2's datasheet range, 3–40 N"):
        get_gripper(GripperConfig(grip_force=100.0))


def test_an_object_between_the_two_openings_is_excluded_for_one_gripper_only():
    rg2, _, _ = evaluate_object(BETWEEN, workers=1)
    robotiq, _, _ = evaluate_object(BETWEEN, workers=1, sim_config=SimConfig(gripper=ROBOTIQ))
    assert rg2.object_class is not ObjectClass.EXCLUDED_TOO_WIDE
    assert robotiq.object_class is ObjectClass.EXCLUDED_TOO_WIDE and "85 mm opening" in robotiq.reason


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_the_2f85_holds_a_bar_across_its_width_in_both_engines(engine):
    bar = make_engine("box:0.2x0.03x0.03", SimConfig(gripper=ROBOTIQ, engine=engine))
    held = bar.evaluate(GraspRect(320, 240, 90, 50), trials=3)
    assert held.success and {t.outcome for t in held.trials} == {Outcome.LIFTED_STABLE}
    wide = bar.to_world(GraspRect(320, 240, 90, 120))  # 120 px: wider than 85 mm at the bar's top
    assert wide.clipped and wide.opening == pytest.approx(0.085)


def test_evaluate_takes_the_gripper_and_its_geometry_from_the_command_line():
    runner = CliRunner()
    result = runner.invoke(app, ["evaluate", "--world", "paper", "urdfs:22", "--gripper", "robotiq-2f85", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["class"] == "graspable" and payload["candidates"]
    excluded = runner.invoke(app, ["evaluate", "--world", "paper", BETWEEN, "--gripper", "robotiq-2f85"])
    assert excluded.exit_code == 0 and "excluded_too_wide" in excluded.output and "85 mm opening" in excluded.output
    unknown = runner.invoke(app, ["evaluate", "urdfs:22", "--gripper", "schunk"])
    assert unknown.exit_code == 2 and "error: --gripper 'schunk': choose one of rg2, robotiq-2f85" in unknown.output


def test_grip_force_is_swept_from_the_command_line_within_the_datasheet_range():
    runner = CliRunner()
    args = [
        "grasp",
        "--world",
        "paper",
        "box:0.2x0.03x0.03",
        "--rect",
        "320",
        "240",
        "90",
        "50",
        "--trials",
        "1",
        "--json",
    ]
    held = runner.invoke(app, [*args, "--gripper", "robotiq-2f85", "--grip-force", "30"])
    assert held.exit_code == 0, held.output
    assert json.loads(held.stdout)["success"]
    refused = runner.invoke(app, [*args, "--grip-force", "50"])
    assert refused.exit_code == 2
    assert refused.output.strip().splitlines() == ["error: --grip-force 50: outside the rg2's datasheet range, 3–40 N"]


def test_a_run_refuses_a_grip_force_outside_the_datasheet_naming_the_option_or_the_files_table(tmp_path):
    """Refused before any object is judged: as ``--grip-force`` on the file's gripper, or as the file's own."""
    runner = CliRunner()
    robotiq = tmp_path / "robotiq.toml"
    robotiq.write_text('[sim.gripper]\nmodel = "robotiq-2f85"\n')
    strong = tmp_path / "strong.toml"
    strong.write_text("[sim.gripper]\ngrip_force = 50.0\n")
    cases = {
        ("--config", str(robotiq), "--grip-force", "10"): "--grip-force 10: outside the robotiq-2f85's datasheet "
        "range, 20–235 N",
        ("--config", str(strong)): f"{strong}: sim.gripper.grip_force 50: outside the rg2's datasheet range, 3–40 N",
    }
    for options, message in cases.items():
        result = runner.invoke(app, ["run", "--objects", "1", "--out", str(tmp_path / "run"), *options])
        assert result.exit_code == 2, result.output
        assert result.output.strip().splitlines() == [f"error: {message}"]
    assert not (tmp_path / "run").exists()


def test_a_run_config_naming_a_gripper_gets_its_datasheet_hand_and_an_arm_holding_it_at_its_length(tmp_path):
    from grasprefine.pipeline import load_config

    path = tmp_path / "run.toml"
    path.write_text('[sim]\nrobot = "ur5"\n\n[sim.gripper]\nmodel = "robotiq-2f85"\ngrip_force = 50.0\n')
    sim = load_config(path).sim
    assert sim.gripper == dataclasses.replace(ROBOTIQ, grip_force=50.0)
    assert sim.mount.tcp_offset == pytest.approx(0.145)  # its 85 mm fingers below a 60 mm palm
    path.write_text('[sim.gripper]\nmodel = "robotiq-2f85"\n\n[sim.mount]\ntcp_offset = 0.16\n')  # an adapter plate
    assert load_config(path).sim.mount.tcp_offset == 0.16
    assert load_config(None).sim == SimConfig() and SimConfig().mount.tcp_offset == GripperConfig().hand_length


def test_the_ur5_carries_the_2f85_at_its_own_length():
    from grasprefine.cli.common import sim_config

    config = sim_config("auto", "paper", robot="ur5", gripper="robotiq-2f85")
    assert config.mount.tcp_offset == pytest.approx(0.145) and config.gripper == ROBOTIQ
    sim = make_engine("box:0.04x0.04x0.04", config)
    ys, xs = sim.image.mask.nonzero()
    assert sim.evaluate(GraspRect(xs.mean(), ys.mean(), 0.0, 60.0), trials=1, seed=0).success
