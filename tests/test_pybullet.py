"""The PyBullet backend against MuJoCo's known answers, every registered engine, the pure image → world mapping,
and the transfer command."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest
from helpers import rect_at
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.fidelity import transfer
from grasprefine.fidelity.transfer import TransferRate, run_transfer, target_engine
from grasprefine.fidelity.views import ObjectView, simulator_view
from grasprefine.pipeline import open_run
from grasprefine.sim import GraspSimulator, Perturbation, SimConfig, TrialConfig
from grasprefine.sim.engines import ENGINES, make_engine
from grasprefine.sim.mapping import image_to_world
from grasprefine.sim.pybullet_backend import PyBulletGraspSimulator
from grasprefine.store import RefinementRow, ViewRow
from grasprefine.types import GraspRect, Outcome


@pytest.fixture(scope="module")
def cube_pybullet(cube_sim):
    return PyBulletGraspSimulator(cube_sim.object, cube_sim.config)


def test_centred_cube_grasp_succeeds_in_pybullet_too(cube_sim, cube_pybullet):
    world = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07))
    for index in range(3):
        result = cube_pybullet.execute(world, Perturbation.draw(cube_sim.config.trial, 0, index))
        assert result.success and result.outcome is Outcome.LIFTED_STABLE
        assert result.rotation_deg < 5.0 and result.score > 0.97
        assert result.lift_m == pytest.approx(0.1, abs=0.01)


def test_far_grasp_is_a_clean_miss_in_pybullet_too(cube_sim, cube_pybullet):
    world = cube_sim.to_world(rect_at(cube_sim, 0.10, 0.0, 0.0, 0.07))
    result = cube_pybullet.execute(world, Perturbation())
    assert result.outcome is Outcome.NO_LIFT and not result.touched and result.score == -1.0


def test_pybullet_trials_are_reproducible(cube_sim, cube_pybullet):
    world = cube_sim.to_world(rect_at(cube_sim, 0.005, 0.0, 20.0, 0.07))
    perturbation = Perturbation.draw(cube_sim.config.trial, 4, 1)
    assert cube_pybullet.execute(world, perturbation) == cube_pybullet.execute(world, perturbation)


def test_pybullet_checks_the_same_simulation_errors(cube_sim):
    # Any object speed counts as "shot away" with this limit: the grasp that succeeds above must now fail.
    config = dataclasses.replace(cube_sim.config, trial=TrialConfig(max_object_speed=-1.0))
    world = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07))
    result = PyBulletGraspSimulator(cube_sim.object, config).execute(world, Perturbation())
    assert result.sim_error is not None and "shot away" in result.sim_error
    assert not result.success and result.score == -1.0


def test_pybullet_moves_the_object_and_scales_its_mass(cube_sim, cube_pybullet):
    world = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07))
    moved = cube_pybullet.execute(world, Perturbation(object_dx=0.1))
    assert moved.outcome is Outcome.NO_LIFT and not moved.touched  # the cube is 10 cm away from the jaws
    turned = cube_pybullet.execute(world, Perturbation(object_dyaw_deg=30.0))
    assert turned.success  # a turned cube still fits the 7 cm opening
    weak = dataclasses.replace(cube_sim.config, gripper=dataclasses.replace(cube_sim.config.gripper, grip_force=3.0))
    heavy = PyBulletGraspSimulator(cube_sim.object, weak).execute(world, Perturbation(mass_scale=30.0))
    assert not heavy.success  # 0.96 kg (9.4 N) against at most 2 × 3 N of friction


@pytest.mark.parametrize(("engine", "robot"), [("mujoco", "floating"), ("mujoco", "ur5"), ("pybullet", "floating")])
def test_every_engine_lifts_the_centred_cube_and_misses_ten_centimetres_away(cube_sim, engine, robot):
    trials = make_engine(cube_sim.object, SimConfig(robot=robot, engine=engine))
    centred = cube_sim.to_world(rect_at(cube_sim, 0.0, 0.0, 0.0, 0.07))
    far = cube_sim.to_world(rect_at(cube_sim, 0.10, 0.0, 0.0, 0.07))
    perturbation = Perturbation.draw(cube_sim.config.trial, 0, 1)
    held = trials.execute(centred, perturbation)
    assert held.success and held.outcome is Outcome.LIFTED_STABLE and held.score > 0.97
    missed = trials.execute(far, perturbation)
    assert missed.outcome is Outcome.NO_LIFT and not missed.touched and missed.score == -1.0


@pytest.mark.parametrize("spec", ["box:0.04x0.04x0.04", "box:0.2x0.03x0.03", "urdfs:22"])
def test_pure_mapping_and_stored_view_equal_the_simulators_mapping_exactly(spec):
    sim = GraspSimulator(spec)
    config = sim.config
    rects = [
        GraspRect(309.3, 224.3, 14.0, 39.2),  # the README's urdfs:22 start grasp
        GraspRect(320.0, 240.0, 0.0, 70.0),
        GraspRect(331.7, 251.2, -63.5, 24.9),
        GraspRect(300.0, 250.0, 90.0, 300.0),  # wider than the gripper: clipped
        GraspRect(40.0, 40.0, 30.0, 50.0),  # on the bare table
    ]
    image = sim.image
    view = ObjectView.from_row(simulator_view(sim, None).row(config.digest))  # through the views table's bytes
    for rect in rects:
        expected = sim.to_world(rect)
        assert image_to_world(rect, sim.camera, image.depth, image.mask, config.trial, config.gripper) == expected
        assert view.to_world(rect, config) == expected
    assert sim.to_world(rects[3]).clipped and sim.to_world(rects[4]).surface_height == 0.0
    if spec == "urdfs:22":  # the mapping before it was a function of the image alone gave this opening
        assert sim.to_world(rects[0]).opening == pytest.approx(0.0417339918130783, abs=1e-12)


def test_transfer_records_count_every_grasp_and_the_rate_names_its_denominator(small_run, monkeypatch):
    runner = CliRunner()
    result = runner.invoke(app, ["transfer", str(small_run), "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout[result.stdout.index("{") :])
    assert set(payload) == {"engine", "records", "summary", "report"}
    with open_run(small_run) as run:
        refinements = run.store.read(RefinementRow)
        views = run.store.read(ViewRow)
    objects = {r.object for r in refinements}
    records = payload["records"]
    assert len(records) == len(objects) + len(refinements)  # one start per object, one refined grasp per refiner
    assert {r["kind"] for r in records} == {"start", "refined:cem"}
    for record in records:
        assert set(record) == {
            "object",
            "kind",
            "engine",
            "samples",
            "successes",
            "holds",
            "mujoco_success",
            "agrees",
            "outcomes",
        }
        assert record["samples"] == 3 and 0 <= record["successes"] <= 3
        assert record["holds"] == (record["successes"] == 3)
        assert record["agrees"] == (record["holds"] == record["mujoco_success"])
    refined = [r for r in records if r["kind"] == "refined:cem"]
    cem = payload["summary"]["refiners"]["cem"]
    assert cem["verified"] == sum(r["mujoco_success"] for r in refined) == sum(r.verified_success for r in refinements)
    assert cem["held"] == sum(r["holds"] and r["mujoco_success"] for r in refined)
    assert cem["verified"] + cem["unverified"] == len(refinements) and cem["starts"] == len(objects)
    assert cem["rate"] == (cem["held"] / cem["verified"] if cem["verified"] else None)
    assert {v.object for v in views} == objects
    assert payload["summary"]["views"]["differing_from_run_image"] == []

    # With the views stored, PyBullet transfer builds no MuJoCo scene and repeats its rows exactly.
    def no_scene(*args, **kwargs):
        raise AssertionError("transfer built a MuJoCo scene")

    before = run_transfer(small_run)
    monkeypatch.setattr(GraspSimulator, "__init__", no_scene)
    again = run_transfer(small_run)
    assert again.rows == before.rows and again.rendered == ()
    rate = TransferRate.of(again.rows)
    assert (rate.verified, rate.held) == (cem["verified"], cem["held"])
    report = (small_run / "report.md").read_text()
    assert f"| cem | pybullet | {cem['held']}/{cem['verified']}" in report
    assert "transfer rate: verified refined grasps holding (all trials) / verified in MuJoCo [95 % CI]" in report


def test_transfer_closes_every_engine_it_opens(small_run, monkeypatch):
    opened, closed = [], []

    def tracked(*args, **kwargs):
        engine = target_engine(*args, **kwargs)
        opened.append(engine)
        close = engine.close
        monkeypatch.setattr(engine, "close", lambda: (closed.append(engine), close())[1])
        return engine

    monkeypatch.setattr(transfer, "target_engine", tracked)
    check = run_transfer(small_run)
    assert len(opened) == len({row.object for row in check.rows}) > 0  # one engine per object
    assert closed == opened


@pytest.fixture(scope="module")
def bar_engines() -> tuple[GraspSimulator, PyBulletGraspSimulator]:
    """The 20 cm bar settled and imaged by each engine."""
    spec = "box:0.2x0.03x0.03"
    return GraspSimulator(spec), make_engine(spec, SimConfig(engine="pybullet"))


def test_the_pybullet_engine_images_the_object_as_mujoco_does(bar_engines):
    mujoco_engine, pybullet_engine = bar_engines
    assert set(ENGINES) == {"mujoco", "pybullet"} and isinstance(pybullet_engine, PyBulletGraspSimulator)
    ours, theirs = pybullet_engine.image, mujoco_engine.image
    assert ours.depth.shape == theirs.depth.shape and ours.camera == theirs.camera
    # The bar lies flat in both, its silhouette the same pixels but for a 2 px rim; its top 3 cm above the table (camera
    # 0.7 m up) in MuJoCo, 2 mm higher in Bullet, which pads every convex piece with a 1 mm collision margin (the
    # bar rests on it and the rays hit it).
    assert float(theirs.depth[theirs.mask].min()) == pytest.approx(0.67, abs=5e-5)
    assert float(ours.depth[ours.mask].min()) == pytest.approx(0.668, abs=2e-4)
    rim = np.ones((5, 5), np.uint8)  # the margin is ≈ 1 px on the table's scale (1.2 mm), plus settling
    assert not (ours.mask & ~cv2.dilate(theirs.mask.astype(np.uint8), rim).astype(bool)).any()
    assert not (cv2.erode(theirs.mask.astype(np.uint8), rim).astype(bool) & ~ours.mask).any()
    assert float(ours.depth[~ours.mask].min()) == pytest.approx(0.7, abs=1e-6)  # the bare table
    assert pybullet_engine.min_width_m == pytest.approx(0.03, abs=5e-4)
    assert pybullet_engine.settle.time_s < pybullet_engine.config.scene.settle_max_time


def test_the_pybullet_engine_evaluates_grasps_like_mujoco(bar_engines):
    mujoco_engine, pybullet_engine = bar_engines
    across, along = GraspRect(320, 240, 90, 50), GraspRect(320, 240, 0, 50)  # across the bar's width, along it
    for engine in bar_engines:
        held, missed = engine.evaluate_many([across, along], trials=2, seed=0, workers=1)
        assert held.success and all(t.outcome is Outcome.LIFTED_STABLE for t in held.trials)
        assert not missed.success  # 20 cm long: no 11 cm opening closes on it lengthwise
    ours, theirs = pybullet_engine.to_world(across), mujoco_engine.to_world(across)
    assert ours.position[:2] == theirs.position[:2] and ours.yaw == theirs.yaw  # the same camera ray
    assert ours.surface_height - theirs.surface_height == pytest.approx(0.002, abs=2e-4)  # Bullet's margin
    assert ours.opening == pytest.approx(theirs.opening, rel=0.01)  # w converted 2 mm nearer the camera


def test_an_unknown_engine_is_one_clear_error():
    with pytest.raises(ValueError, match="engine must be one of 'mujoco', 'pybullet', got 'bullet'"):
        make_engine("box:0.04x0.04x0.04", SimConfig(engine="bullet"))


def test_evaluate_and_refine_run_in_pybullet_from_the_command_line(tmp_path):
    runner = CliRunner()
    evaluated = runner.invoke(
        app, ["evaluate", "--world", "paper", "box:0.2x0.03x0.03", "--engine", "pybullet", "--json"]
    )
    assert evaluated.exit_code == 0, evaluated.output
    payload = json.loads(evaluated.stdout)
    assert payload["class"] == "graspable" and payload["candidates"]
    assert all(len(c["outcomes"]) == 3 for c in payload["candidates"])
    args = [
        "refine",
        "--world",
        "paper",
        "box:0.2x0.03x0.03",
        "--rect",
        "320",
        "255",
        "60",
        "40",
        "--engine",
        "pybullet",
    ]
    refined = runner.invoke(app, [*args, "--refiner", "cem", "--budget", "60", "--json"])
    assert refined.exit_code == 0, refined.output
    result = json.loads(refined.stdout)
    assert not result["start_success"] and 0 < result["trials_used"] <= 60 and len(result["verification_outcomes"]) == 3
    for bad, message in (
        (["--engine", "bullet"], "error: --engine 'bullet': choose one of mujoco, pybullet"),
        (
            ["--engine", "pybullet", "--video", str(tmp_path / "clip.mp4")],
            "--video: the pybullet engine cannot film a trial (use --engine mujoco)",
        ),
    ):
        failed = runner.invoke(app, ["grasp", "box:0.2x0.03x0.03", "--rect", "320", "240", "90", "50", *bad])
        assert failed.exit_code == 2 and message in failed.output
        assert not (tmp_path / "clip.mp4").exists()


def test_a_run_in_pybullet_stores_its_engine_and_caches_apart(tmp_path):
    from grasprefine.pipeline import RunConfig, run_experiment

    config = RunConfig(objects=1, refiners=("cem",), refine="failed", budget=30, sim=SimConfig(engine="pybullet"))
    assert config.sim.digest != SimConfig().digest  # another engine's trials never answer for MuJoCo's
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    with open_run(tmp_path) as run:
        assert run.config.sim.engine == "pybullet" and run.store.read(RefinementRow)


def test_an_engine_refuses_a_robot_it_does_not_model():
    with pytest.raises(ValueError, match="robot 'ur5': the pybullet engine models only floating"):
        make_engine("box:0.04x0.04x0.04", SimConfig(engine="pybullet", robot="ur5"))
    from grasprefine.pipeline import RunConfig

    with pytest.raises(ValueError, match="robot 'ur5': "):  # a run's settings are refused when they are made
        RunConfig(sim=SimConfig(engine="pybullet", robot="ur5"))
