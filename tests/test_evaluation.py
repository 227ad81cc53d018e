"""Candidate evaluation: labelled candidates tried in simulation, and the object's class."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.evaluation import (
    Judging,
    ObjectClass,
    drawn_order,
    evaluate_object,
    judging_order,
    label_simulator_image,
)
from grasprefine.objects import ObjectConfig
from grasprefine.sim import GraspSimulator, GripperConfig, SimConfig


@pytest.mark.parametrize("spec", ["box:0.04x0.04x0.04", "cylinder:0.025x0.08", "box:0.2x0.03x0.03"])
def test_best_geometric_candidate_succeeds_on_simple_shapes(spec):
    evaluation, _, _ = evaluate_object(spec, trials=3, seed=0, workers=1)
    assert evaluation.object_class is ObjectClass.GRASPABLE
    best = evaluation.results[evaluation.best_index]
    assert best.success and best.score > 0.9


def test_judging_order_puts_the_candidates_that_succeeded_in_every_trial_first_then_by_score():
    def result(success: bool, score: float) -> SimpleNamespace:
        return SimpleNamespace(success=success, score=score)

    results = [result(False, 0.9), result(True, 0.5), result(True, 0.8), result(False, -0.2), result(True, 0.8)]
    assert judging_order(results) == [2, 4, 1, 0, 3]  # ties keep the labeller's order
    assert judging_order([]) == []


def test_the_drawn_orders_first_failure_is_a_uniform_draw_among_the_failed_candidates():
    failed = (1, 2, 5)  # of six candidates; the other three succeed
    firsts = [next(i for i in drawn_order(6, np.random.default_rng(seed)) if i in failed) for seed in range(3000)]
    counts = np.bincount(firsts, minlength=6)
    assert set(np.flatnonzero(counts)) == set(failed)
    # 1000 expected each; a binomial(3000, 1/3) count (sd 25.8) lies outside ±110 (4.3 sd) 1 time in 50,000
    assert all(abs(counts[i] - 1000) < 110 for i in failed)
    rng = np.random.default_rng(0)
    assert sorted(drawn_order(6, rng)) == list(range(6)) and drawn_order(0, rng) == []
    # Where every candidate failed, the first is the draw among all of them: integers(count) of the same generator
    assert all(drawn_order(7, np.random.default_rng(s))[0] == np.random.default_rng(s).integers(7) for s in range(50))


def test_judging_until_a_success_and_a_failure_needs_the_drawn_orders_generator():
    with pytest.raises(ValueError, match="order_rng"):
        evaluate_object("box:0.04x0.04x0.04", workers=1, judging=Judging.UNTIL_SUCCESS_AND_FAILURE)


def test_labeller_reads_depth_not_the_ground_truth_mask():
    sim = GraspSimulator("urdfs:3")
    labels = label_simulator_image(sim)
    overlap = (labels.mask & sim.image.mask).sum() / (labels.mask | sim.image.mask).sum()
    assert overlap > 0.98  # segmented from depth, agrees with the renderer's segmentation
    assert labels.mask is not sim.image.mask


def test_too_wide_object_is_excluded():
    evaluation, _, _ = evaluate_object("box:0.15x0.15x0.05")
    assert evaluation.object_class is ObjectClass.EXCLUDED_TOO_WIDE
    assert "exceeds" in evaluation.reason and evaluation.candidates == ()


def test_object_the_labeller_cannot_take_has_no_candidates():
    # 105 mm fits the 110 mm opening in principle, but not with the labeller's clearance margin.
    evaluation, _, _ = evaluate_object("box:0.105x0.105x0.03")
    assert evaluation.object_class is ObjectClass.NO_CANDIDATES
    assert evaluation.reason


def test_candidates_that_all_fail_make_the_object_ungraspable_by_geometry():
    heavy = ObjectConfig(density=4000.0)  # 1 kg, beyond a 3 N grip
    config = SimConfig(gripper=GripperConfig(grip_force=3.0))
    evaluation, _, _ = evaluate_object("box:0.05x0.05x0.1", sim_config=config, object_config=heavy, workers=1)
    assert evaluation.object_class is ObjectClass.UNGRASPABLE_GEOMETRY
    assert evaluation.candidates and not any(r.success for r in evaluation.results)


def test_broken_object_is_an_error_with_its_reason(tmp_path):
    evaluation, sim, _ = evaluate_object(str(tmp_path / "missing.obj"))
    assert evaluation.object_class is ObjectClass.ERROR and "no such file" in evaluation.reason and sim is None


def test_parallel_evaluation_equals_serial():
    serial, _, _ = evaluate_object("urdfs:9", workers=1)
    parallel, _, _ = evaluate_object("urdfs:9", workers=2)
    for payload in (serial, parallel):
        payload.seconds.clear()
    assert json.dumps(serial.to_dict()) == json.dumps(parallel.to_dict())


def test_label_cli_prints_candidates_and_writes_an_overlay(tmp_path):
    result = CliRunner().invoke(
        app, ["label", "--world", "paper", "box:0.2x0.03x0.03", "--json", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    candidates = json.loads(result.output)["candidates"]
    assert candidates and len(candidates[0]["rect"]) == 4 and "normal_deviation_deg" in candidates[0]
    assert (tmp_path / "overlay.png").stat().st_size > 1000


def test_evaluate_cli_reports_class_and_outcomes(tmp_path):
    result = CliRunner().invoke(
        app, ["evaluate", "--world", "paper", "box:0.04x0.04x0.04", "--trials", "2", "--json", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["class"] == ObjectClass.GRASPABLE
    assert all(len(c["outcomes"]) == 2 for c in payload["candidates"])
    assert (tmp_path / "overlay.png").is_file()


def test_evaluate_cli_fails_for_a_broken_object(tmp_path):
    result = CliRunner().invoke(app, ["evaluate", "--world", "paper", str(tmp_path / "nothing.stl")])
    assert result.exit_code == 2 and "no such file" in result.output
