"""Planning from a capture alone: the 2.5D reconstruction against known solids, the frames a planned grasp is
handed back in, and ``grasprefine plan`` end to end on a rendered capture (and its bad inputs)."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.geometry import world_to_pixel
from grasprefine.labeling.capture import Capture, CaptureError, load_extrinsics
from grasprefine.planning import ReconstructionConfig, reconstruct
from grasprefine.planning.plan import GraspPose, capture_rect
from grasprefine.sensing import DepthSensorConfig, apply_depth_sensor
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect, WorldGrasp

LOOKING_DOWN = np.array([[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.7], [0, 0, 0, 1]], dtype=float)
"""Camera-to-world pose of the overhead camera 0.7 m above the table (OpenCV axes)."""


def overhead_capture(sim: GraspSimulator, depth: np.ndarray | None = None) -> Capture:
    return Capture(sim.image.depth if depth is None else depth, sim.camera, LOOKING_DOWN)


def in_world(reconstruction, points: np.ndarray) -> np.ndarray:
    """Table-frame points of a reconstruction in the world, through the capture's camera pose."""
    camera = points @ reconstruction.camera_from_table[:3, :3].T + reconstruction.camera_from_table[:3, 3]
    return camera @ LOOKING_DOWN[:3, :3].T + LOOKING_DOWN[:3, 3]


@pytest.mark.parametrize(
    ("spec", "footprint", "height"),
    [("box:0.06x0.04x0.03", (0.06, 0.04), 0.03), ("cylinder:0.025x0.05", (0.05, 0.05), 0.05)],
)
def test_reconstruction_of_exact_depth_is_the_solid_where_it_stands(spec, footprint, height):
    sim = GraspSimulator(spec)
    cell = ReconstructionConfig().cell_m
    rec = reconstruct(overhead_capture(sim))
    assert rec.mesh.is_watertight
    low, high = in_world(rec, rec.mesh.bounds)[0], in_world(rec, rec.mesh.bounds)[1]
    world_low, world_high = np.minimum(low, high), np.maximum(low, high)
    # Where it stands: the footprint's corners within one cell of the settled solid's, its base on the table.
    rest = np.asarray(sim.settle.position)
    expected_low = [rest[0] - footprint[0] / 2, rest[1] - footprint[1] / 2]
    expected_high = [rest[0] + footprint[0] / 2, rest[1] + footprint[1] / 2]
    assert np.allclose(world_low[:2], expected_low, atol=cell)
    assert np.allclose(world_high[:2], expected_high, atol=cell)
    assert world_low[2] == pytest.approx(0.0, abs=1e-6)
    assert rec.height_m == pytest.approx(height, abs=ReconstructionConfig().layer_m)
    # The volume of the solid within the footprint's one-cell rim (a cylinder's is filled to its hull).
    true_volume = sim.object.volume()
    rim = 2 * (footprint[0] + footprint[1]) * cell / 2 * height
    assert abs(rec.mesh.volume - true_volume) < rim + 0.03 * true_volume


def test_reconstruction_of_noisy_depth_stays_within_the_sensors_error():
    sim = GraspSimulator("box:0.06x0.04x0.03")
    sensed = apply_depth_sensor(sim.image.depth, sim.camera, DepthSensorConfig.realistic(), np.random.default_rng(0))
    rec = reconstruct(overhead_capture(sim, sensed))
    assert rec.mesh.is_watertight
    assert rec.height_m == pytest.approx(0.03, abs=0.003)
    assert rec.mesh.volume == pytest.approx(0.06 * 0.04 * 0.03, rel=0.25)


def test_a_capture_of_the_bare_table_has_no_object(tmp_path):
    sim = GraspSimulator("box:0.06x0.04x0.03")
    table = Capture(np.full_like(sim.image.depth, 0.7), sim.camera, LOOKING_DOWN, tmp_path / "depth.npy")
    with pytest.raises(CaptureError, match=r"depth\.npy: no object stands above the table"):
        reconstruct(table)


def test_a_planned_grasp_is_drawn_where_the_camera_sees_it():
    sim = GraspSimulator("box:0.06x0.04x0.03")
    capture = overhead_capture(sim)
    centre = np.array([0.01, -0.02, 0.02])  # world, metres
    yaw = math.radians(30.0)
    # The grasp in the camera frame: the world point and closing axis through the inverse of the camera pose.
    world_from_camera = LOOKING_DOWN
    camera_from_world = np.linalg.inv(world_from_camera)
    pose = GraspPose(tuple(centre), (0.0, 0.0, -1.0), (math.cos(yaw), math.sin(yaw), 0.0), 0.05)
    in_camera = pose.transformed(camera_from_world)
    assert in_camera.approach == pytest.approx((0.0, 0.0, 1.0))  # down the table is along the optical axis
    rect = capture_rect(in_camera, capture)
    u, v, depth = world_to_pixel(sim.camera, centre)
    assert (rect.x, rect.y) == pytest.approx((u, v), abs=1e-9)
    assert rect.theta == pytest.approx(30.0)  # counter-clockwise on screen is counter-clockwise in the world
    assert rect.w == pytest.approx(0.05 * sim.camera.fx / depth)
    assert in_camera.transformed(world_from_camera).centre_m == pytest.approx(tuple(centre))


def test_a_grasp_on_a_turned_and_moved_reconstruction_comes_back_in_the_capture():
    """The simulation's resting pose (body = table frame) is undone before the table frame is placed in the camera."""
    from types import SimpleNamespace

    from grasprefine.planning.plan import capture_pose
    from grasprefine.sim.engine import SettleReport

    turn = math.radians(30.0)
    rest = SettleReport(0.2, (0.01, -0.02, 0.0), (math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)))
    camera_from_table = np.linalg.inv(LOOKING_DOWN)  # the table frame is the world here
    reconstruction = SimpleNamespace(camera_from_table=camera_from_table)
    # A grasp at table-frame (0.03, 0, 0.02), closing along table x, as the simulation sees it after the turn.
    in_table, closing = np.array([0.03, 0.0, 0.02]), np.array([1.0, 0.0, 0.0])
    rotation = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0], [0, 0, 1]])
    in_sim = rotation @ in_table + np.array(rest.position)
    world = WorldGrasp(tuple(in_sim), turn, 0.05, 0.1, False, 0.05, 0.04)
    pose = capture_pose(world, SimpleNamespace(settle=rest), reconstruction)
    expected = camera_from_table[:3, :3] @ in_table + camera_from_table[:3, 3]
    assert pose.centre_m == pytest.approx(tuple(expected), abs=1e-9)
    assert pose.closing_axis == pytest.approx(tuple(camera_from_table[:3, :3] @ closing), abs=1e-9)
    assert pose.approach == pytest.approx((0.0, 0.0, 1.0), abs=1e-9)


def test_the_rectangle_is_drawn_at_the_surface_the_jaws_close_on():
    # Off the optical axis, the fingertips 20 mm below the surface project elsewhere than the surface does.
    sim = GraspSimulator("box:0.06x0.04x0.03")
    surface = np.array([0.08, 0.05, 0.03])  # world, metres
    tips = surface - np.array([0.0, 0.0, 0.02])
    pose = GraspPose(tuple(tips), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), 0.05).transformed(np.linalg.inv(LOOKING_DOWN))
    rect = capture_rect(pose, overhead_capture(sim), lift_m=0.02)
    u, v, depth = world_to_pixel(sim.camera, surface)
    assert (rect.x, rect.y) == pytest.approx((u, v), abs=1e-9)
    assert rect.w == pytest.approx(0.05 * sim.camera.fx / depth)
    unlifted = capture_rect(pose, overhead_capture(sim))
    assert abs(unlifted.x - u) > 0.5  # the parallax the lift removes: half a pixel and more here


def test_extrinsics_files(tmp_path):
    transform = [[0, -1, 0, 0.5], [-1, 0, 0, 0.0], [0, 0, -1, 0.7], [0, 0, 0, 1]]
    (tmp_path / "bare.json").write_text(json.dumps(transform))
    (tmp_path / "keyed.json").write_text(json.dumps({"camera_to_base": transform}))
    for name in ("bare.json", "keyed.json"):
        assert np.array_equal(load_extrinsics(tmp_path / name), np.array(transform, dtype=float))
    scaled = [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]
    (tmp_path / "scaled.json").write_text(json.dumps(scaled))
    with pytest.raises(CaptureError, match=r"scaled\.json: the camera-to-robot transform must be a 4×4 rigid"):
        load_extrinsics(tmp_path / "scaled.json")
    (tmp_path / "other.json").write_text(json.dumps({"pose": transform}))
    with pytest.raises(CaptureError, match="camera_to_base"):
        load_extrinsics(tmp_path / "other.json")


@pytest.fixture(scope="module")
def box_capture(tmp_path_factory):
    """A rendered box written as a user's capture: depth (.npy, metres), camera file, extrinsics."""
    sim = GraspSimulator("box:0.06x0.04x0.03")
    folder = tmp_path_factory.mktemp("plan")
    np.save(folder / "depth.npy", sim.image.depth)
    camera = sim.camera
    settings = {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy, "pixel_origin": "corner"}
    (folder / "camera.json").write_text(json.dumps(settings | {"height_m": 0.7}))
    (folder / "base.json").write_text(json.dumps(LOOKING_DOWN.tolist()))  # the robot's base at the world origin
    return sim, folder


def test_plan_returns_grasps_that_hold_the_true_object(box_capture):
    sim, folder = box_capture
    args = ["plan", "--depth", str(folder / "depth.npy"), "--camera", str(folder / "camera.json")]
    args += ["--extrinsics", str(folder / "base.json"), "--world", "paper", "--top", "2", "--out", str(folder / "out")]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    plan = json.loads(result.stdout)
    assert plan["world"] == "paper" and plan["method"] == "reconstruct" and plan["fallback"] is None
    assert 1 <= len(plan["grasps"]) <= 2
    assert (folder / "out" / "overlay.png").is_file()
    assert json.loads((folder / "out" / "plan.json").read_text())["grasps"] == plan["grasps"]
    best = plan["grasps"][0]
    assert best["p"] >= 0.9 and best["ci"][0] <= best["p"] <= best["ci"][1] and best["success"] is True
    text = CliRunner().invoke(app, args).stdout.splitlines()
    assert "labeller candidates on the reconstruction's image" in text[0]
    assert next(line.split(" samples ")[1][0] for line in text if " samples " in line) == "✓"  # the best's verdict
    # The robot frame is the world here: the grasp sits on the box (30 mm high, settled at the origin), the
    # gripper comes straight down and closes in the table plane.
    x, y, z = best["robot"]["centre_m"]
    assert abs(x) < 0.03 + 0.002 and abs(y) < 0.02 + 0.002 and 0.0 < z < 0.03
    assert best["robot"]["approach"] == pytest.approx([0.0, 0.0, -1.0], abs=2e-3)
    assert best["camera"]["approach"] == pytest.approx([0.0, 0.0, 1.0], abs=2e-3)
    assert abs(best["robot"]["closing_axis"][2]) < 2e-3
    yaw = math.degrees(math.atan2(best["robot"]["closing_axis"][1], best["robot"]["closing_axis"][0]))
    assert (yaw - best["rect"][2] + 90.0) % 180.0 - 90.0 == pytest.approx(0.0, abs=0.5)  # θ is the world yaw
    # Executed on the true box from its rectangle in the capture, the best grasp holds.
    from grasprefine.types import GraspRect

    held = sim.evaluate(GraspRect(*best["rect"]), trials=3, seed=99)
    assert held.success


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--method", "magic", "--method 'magic': choose one of reconstruct, network, network-first, both"),
        ("--extrinsics", "{folder}/missing.json", "{folder}/missing.json: no such extrinsics file"),
        ("--depth", "{folder}/table.npy", "{folder}/table.npy: no object stands above the table plane"),
        (
            "--budget",
            "50",
            "--budget 50: the robust objective needs at least 100 uncertainty samples (what one new grasp may cost), "
            "or 0 for no refinement",
        ),
        ("--mass-kg", "0", "--mass-kg 0: must be a positive number"),
        ("--friction", "inf", "--friction inf: must be a positive number"),
    ],
)
def test_plan_bad_input_is_one_line_and_status_2(box_capture, option, value, message):
    sim, folder = box_capture
    np.save(folder / "table.npy", np.full_like(sim.image.depth, 0.7))
    options = {"--depth": str(folder / "depth.npy"), "--camera": str(folder / "camera.json")}
    options[option] = value.format(folder=folder)
    result = CliRunner().invoke(app, ["plan", *(item for pair in options.items() for item in pair)])
    assert result.exit_code == 2
    assert result.output.strip().splitlines()[-1] == f"error: {message.format(folder=folder)}"


@pytest.mark.parametrize(
    ("method", "options", "message"),
    [
        ("network", ["--budget", "50"], "--budget: --method network simulates nothing (these do: reconstruct, "),
        ("network", ["--refiner", "learned"], "--refiner: --method network simulates nothing"),
        ("network", ["--refiner-setting", "samples=8"], "--refiner-setting: --method network simulates nothing"),
        ("network", ["--mass-kg", "0.2"], "--mass-kg: --method network simulates nothing"),
        ("network", ["--friction", "0.5"], "--friction: --method network simulates nothing"),
        ("network", ["--grip-force", "30"], "--grip-force: --method network simulates nothing"),
        ("reconstruct", ["--model", "m.pt"], "--model m.pt: --method reconstruct judges by no learned model"),
    ],
)
def test_plan_refuses_an_option_its_method_would_leave_unused(method, options, message):
    """Checked before the capture is read (the files here do not exist)."""
    command = ["plan", "--depth", "d.png", "--camera", "c.json", "--method", method, *options]
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), lines


def test_a_mass_and_friction_the_user_gives_are_the_objects_and_no_longer_assumed(tmp_path):
    from grasprefine.objects import load_object
    from grasprefine.planning.plan import PlanConfig, write_object

    rec = reconstruct(overhead_capture(GraspSimulator("box:0.06x0.04x0.03")))
    assumed = load_object(str(write_object(rec, PlanConfig(), tmp_path)))
    given = load_object(str(write_object(rec, PlanConfig(mass_kg=0.25, friction=0.8), tmp_path)))
    assert given.mass_kg == 0.25 and given.material.friction == 0.8
    assert "materials.toml" in given.material.mass_source
    assert assumed.mass_kg == pytest.approx(500 * rec.mesh.volume, rel=0.05)  # the paper world's 500 kg/m³
    with pytest.raises(ValueError, match="mass_kg 0: must be a positive number"):
        PlanConfig(mass_kg=0.0)


def test_the_network_method_needs_a_model_of_robust_success(box_capture):
    from grasprefine.planning import PlanConfig, PlanError, plan_capture
    from grasprefine.sim import SimConfig

    sim, _ = box_capture
    with pytest.raises(PlanError, match="no learned model of robust success ships for the paper world"):
        plan_capture(overhead_capture(sim), PlanConfig(method="network"), SimConfig(world="paper"))


def test_the_network_method_plans_with_the_shipped_realistic_model_silently(box_capture):
    from grasprefine.planning import PlanConfig, plan_capture

    sim, folder = box_capture
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the realistic world's own model: no mismatch to warn about
        plan = plan_capture(overhead_capture(sim), PlanConfig(method="network", top=2))
    assert plan.method == "network" and 1 <= len(plan.grasps) <= 2
    assert all(
        g.judged_by.startswith("network (shipped; trained in the realistic world for robust") for g in plan.grasps
    )
    assert all(g.success is None and g.to_dict()["success"] is None for g in plan.grasps)  # a prediction decides none
    # Its candidates are the labeller's on the capture (as `label --depth` finds them), whatever `top` is.
    files = ["--depth", str(folder / "depth.npy"), "--camera", str(folder / "camera.json")]
    labelled = CliRunner().invoke(app, ["label", *files, "--json", "--out", str(folder / "labelled")])
    assert plan.candidates == len(json.loads(labelled.output)["candidates"]) >= 2  # more than top=1 below
    assert plan_capture(overhead_capture(sim), PlanConfig(method="network", top=1)).candidates == plan.candidates


def test_network_first_plans_with_the_network_where_it_can_judge_the_capture(box_capture):
    from grasprefine.planning import PlanConfig, plan_capture

    sim, _ = box_capture
    capture = overhead_capture(sim)
    network = plan_capture(capture, PlanConfig(method="network", top=2))
    first = plan_capture(capture, PlanConfig(method="network-first", top=2))
    assert first.method == "network-first" and first.fallback is None and first.reconstruction is None
    assert [g.to_dict() for g in first.grasps] == [g.to_dict() for g in network.grasps]


@pytest.mark.parametrize(("tilt_deg", "refused"), [(5.0, False), (15.0, True)])
def test_the_network_refuses_a_view_not_from_above(box_capture, tilt_deg, refused):
    from grasprefine.planning.network import MAX_TILT_DEG, NotOverheadError, check_overhead

    assert MAX_TILT_DEG == 10.0
    sim, _ = box_capture
    turn = math.radians(tilt_deg)
    plane = np.array([0.0, math.sin(turn), -math.cos(turn), 0.7])  # the table's plane in the camera frame
    if refused:
        with pytest.raises(NotOverheadError, match=f"looks {tilt_deg:.0f}° away from straight down"):
            check_overhead(overhead_capture(sim), plane)
    else:
        check_overhead(overhead_capture(sim), plane)


def test_network_first_gives_the_reconstruction_a_capture_the_network_cannot_judge(box_capture, monkeypatch):
    from grasprefine.planning import Plan, PlanConfig, plan_capture
    from grasprefine.planning import plan as planning
    from grasprefine.planning.network import NotOverheadError

    def tilted(capture, plane):
        raise NotOverheadError(capture.source, "the camera looks 15° away from straight down")

    reconstructed = Plan("network-first", "realistic", (), 4, {"pieces": 1}, seconds={"total": 2.0})
    monkeypatch.setattr(planning, "check_overhead", tilted)
    monkeypatch.setattr(planning, "plan_with_reconstruction", lambda inputs: reconstructed)
    sim, _ = box_capture
    plan = plan_capture(overhead_capture(sim), PlanConfig(method="network-first"))
    assert plan.fallback == "the camera looks 15° away from straight down"
    assert plan.candidates == 4 and plan.reconstruction == {"pieces": 1}
    assert plan.labelled_reconstruction and not dataclasses.replace(plan, fallback=None).labelled_reconstruction
    assert plan.seconds["total"] == pytest.approx(2.0 + plan.seconds["network"]) and plan.seconds["network"] > 0


def test_network_first_plans_by_reconstruction_in_a_world_without_a_model_and_says_why(box_capture):
    from grasprefine.planning import PlanConfig, plan_capture
    from grasprefine.sim import SimConfig

    sim, _ = box_capture
    config = PlanConfig(method="network-first", top=1, budget=0)
    plan = plan_capture(overhead_capture(sim), config, SimConfig(world="paper"))
    assert plan.fallback.startswith("no learned model of robust success ships for the paper world")
    assert plan.reconstruction is not None and plan.grasps[0].judged_by == "simulation on the reconstruction"
    assert plan.to_dict()["fallback"] == plan.fallback and "network" in plan.seconds


def test_the_network_method_judges_on_the_capture_alone(box_capture):
    from grasprefine.agents.learned import ObjectiveMismatchWarning
    from grasprefine.learning.model import default_model_path
    from grasprefine.planning import PlanConfig, plan_capture
    from grasprefine.sim import SimConfig

    sim, _ = box_capture
    config = PlanConfig(method="network", model_path=default_model_path(), top=3)
    with pytest.warns(ObjectiveMismatchWarning, match="learned the paper objective"):
        plan = plan_capture(overhead_capture(sim), config, SimConfig())
    assert plan.method == "network" and plan.reconstruction is None and 1 <= len(plan.grasps) <= 3
    probabilities = [g.p for g in plan.grasps]
    assert probabilities == sorted(probabilities, reverse=True) and all(0.0 <= p <= 1.0 for p in probabilities)
    for grasp in plan.grasps:
        assert grasp.ci is None and grasp.samples == 0 and grasp.judged_by.startswith("network")
        row, col = int(grasp.rect.y), int(grasp.rect.x)
        assert sim.image.mask[row - 3 : row + 4, col - 3 : col + 4].any()  # on the box
        # The centre is the grasp depth below the box's top (30 mm high, camera 0.7 m above the table).
        assert grasp.camera.centre_m[2] == pytest.approx(0.7 - 0.03 + sim.config.trial.grasp_depth, abs=0.002)
        assert grasp.camera.approach == pytest.approx((0.0, 0.0, 1.0), abs=1e-3)
        assert grasp.camera.opening_m == pytest.approx(grasp.rect.w * 0.67 / sim.camera.fx, rel=0.01)


def test_a_rectangle_of_the_reconstruction_goes_to_the_capture_and_back(box_capture, tmp_path):
    """sim_rect undoes capture_pose: the reconstruction's rectangle, handed to the capture and mapped back."""
    from grasprefine.labeling import LabelerConfig
    from grasprefine.planning.plan import PlanConfig, PlanInputs, capture_pose, reconstructed, sim_rect
    from grasprefine.sim import SimConfig

    sim, _ = box_capture
    inputs = PlanInputs(overhead_capture(sim), PlanConfig(), SimConfig(), None, LabelerConfig(), print, tmp_path)
    solid = reconstructed(inputs, {})
    for rect in (GraspRect(310.0, 236.0, 20.0, 60.0), GraspRect(330.0, 244.0, -75.0, 50.0)):
        world = solid.sim.to_world(rect)
        pose = capture_pose(world, solid.sim, solid.reconstruction)
        back = sim_rect(pose, solid, world.surface_height - world.position[2])
        assert back.as_tuple() == pytest.approx(rect.as_tuple(), abs=1e-6)


def test_both_judges_the_networks_proposals_on_the_reconstruction(box_capture):
    from grasprefine.learning.model import default_model_path
    from grasprefine.planning import PlanConfig, plan_capture
    from grasprefine.sim import SimConfig

    sim, _ = box_capture
    config = PlanConfig(method="both", model_path=default_model_path(), top=1, budget=0)
    with pytest.warns(UserWarning):  # the shipped model learned the paper objective
        plan = plan_capture(overhead_capture(sim), config, SimConfig())
    assert plan.method == "both" and plan.reconstruction is not None and len(plan.grasps) == 1
    grasp = plan.grasps[0]
    assert grasp.judged_by == "simulation on the reconstruction" and grasp.samples >= 10
    assert grasp.source.startswith("network search from candidate")
    assert "network" in plan.seconds and grasp.p >= 0.9


def test_a_plan_whose_candidates_all_fail_refines_the_best_and_records_the_refinement(box_capture, monkeypatch):
    from grasprefine.agents import CEMConfig
    from grasprefine.objectives.robust import RobustConfig
    from grasprefine.planning import PlanConfig, plan_capture
    from grasprefine.planning import plan as planning
    from grasprefine.sim import SimConfig

    judged = planning.estimate_robust  # the candidates' judge only: the refinement estimates as it does
    monkeypatch.setattr(planning, "estimate_robust", lambda *a, **k: dataclasses.replace(judged(*a, **k), trials=()))
    sim, _ = box_capture
    cheap = RobustConfig(max_samples=4, min_samples=2, batch=2, verify_samples=4, centre_budget=0, confirm=False)
    settings = CEMConfig(samples=4)
    config = PlanConfig(top=1, budget=8, robust=cheap, refiner_config=settings)
    plan = plan_capture(overhead_capture(sim), config, SimConfig(world="paper"))
    refinement = plan.to_dict()["refinement"]
    assert refinement["refiner"] == "cem" and refinement["settings"] == dataclasses.asdict(settings)
    assert 0 < refinement["trials_used"] <= 8 and refinement["centre_trials_used"] == 0
    # The start is a robust success once estimated for the refiner (the candidates' failures were forced), so
    # its search stops there: the candidate comes back as verified on the fresh samples, not as "refined".
    verified = [g for g in plan.grasps if g.source.endswith(", verified on fresh samples (cem found no better grasp)")]
    assert verified == list(plan.grasps[:1]) and verified[0].samples == 4  # the fresh samples rank first
    assert refinement["verified_success"] == (verified[0].p >= cheap.target_p)
    with pytest.raises(ValueError, match="refiner 'dqn' takes a DQNConfig, got CEMConfig"):
        PlanConfig(refiner="dqn", refiner_config=settings)


def test_a_refinement_that_moves_the_grasp_adds_it_as_refined_beside_the_candidate(box_capture, monkeypatch):
    from grasprefine.objectives.robust import RobustConfig
    from grasprefine.planning import PlanConfig, plan_capture
    from grasprefine.planning import plan as planning
    from grasprefine.sim import SimConfig

    judged = planning.estimate_robust
    monkeypatch.setattr(planning, "estimate_robust", lambda *a, **k: dataclasses.replace(judged(*a, **k), trials=()))
    cheap = RobustConfig(max_samples=4, min_samples=2, batch=2, verify_samples=4, centre_budget=0, confirm=False)
    searched = planning.run_refiner

    def moves_two_pixels(refiner, session, seed):  # the search's own result, its best grasp 2 px aside
        result = searched(refiner, session, seed=seed)
        moved = dataclasses.replace(result.start, x=result.start.x + 2.0)
        verification = judged(session.simulator, moved, cheap, 99, workers=1)
        return dataclasses.replace(result, best=moved, verification=verification)

    monkeypatch.setattr(planning, "run_refiner", moves_two_pixels)
    sim, _ = box_capture
    plan = plan_capture(overhead_capture(sim), PlanConfig(top=3, budget=8, robust=cheap), SimConfig(world="paper"))
    sources = [g.source for g in plan.grasps]
    refined = [g for g in plan.grasps if g.source.startswith("refined by cem from candidate ")]
    assert len(refined) == 1 and refined[0].samples == 4, sources
    assert not any("verified on fresh samples" in source for source in sources)
    assert any(source.startswith("candidate ") for source in sources)  # the candidate it started from stays
