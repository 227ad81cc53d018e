"""The objective setting: ``paper`` keeps the paper's N-trial judge (its recorded grasp and candidate results:
test_golden; a refiner's trajectory may change with the physics build, so its properties are tested), ``robust``
judges, rewards, stops, centres and verifies by robust success, for every refiner, in sessions, candidate
evaluation, the run and the CLI."""

from __future__ import annotations

import contextlib
import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from grasprefine.agents import REFINERS, DQNConfig, make_refiner, run_refiner
from grasprefine.agents.learned import ObjectiveMismatchWarning
from grasprefine.cli import app
from grasprefine.envs import DEFAULT_OBJECT, DEFAULT_START
from grasprefine.evaluation import Judging, ObjectClass, drawn_order, evaluate_object, judging_order
from grasprefine.objectives import OBJECTIVES, PaperObjective, RobustObjective, make_objective
from grasprefine.objectives.centre import centre
from grasprefine.objectives.robust import (
    CONFIRMATION_FIRST_SAMPLE,
    VERIFICATION_FIRST_SAMPLE,
    RobustConfig,
    confirmation_first_sample,
    estimate_robust,
)
from grasprefine.pipeline import RunConfig, load_config, open_run, run_experiment
from grasprefine.pipeline.config import config_from_dict, run_config
from grasprefine.pipeline.tasks import START_DRAW, object_rng
from grasprefine.refinement import BudgetExhaustedError, RefinementSession
from grasprefine.report import RunSummary, write_report
from grasprefine.sim import GraspSimulator
from grasprefine.store import CandidateRow, ObjectRow, RefinementRow, VerificationTrialRow
from grasprefine.types import GraspRect

PAPER_BUDGET = 60
"""Simulated trials of the paper-objective refinements on the bar."""

SMALL = RobustConfig(max_samples=10, min_samples=5, batch=5, verify_samples=10, centre_budget=30, centre_samples=5)
"""A cheap robust estimator for the tests of bookkeeping (the bar test uses the defaults); with ``p* = 0.9`` its
10 samples never give an ``accept``, so a search under it never meets the stop rule."""
REACHABLE = dataclasses.replace(SMALL, target_p=0.7, centre_budget=60)
"""SMALL with ``p* = 0.7``: 10 successes of 10 are an ``accept`` (Wilson lower bound 0.72), so searches stop and
centre."""


@pytest.fixture(scope="module")
def bar() -> GraspSimulator:
    return GraspSimulator(DEFAULT_OBJECT)


@pytest.mark.parametrize("name", ["cem", "dqn", "hill", "random"])
def test_paper_objective_refinement_keeps_its_budget_and_never_ends_below_its_start(bar, name):
    # The trajectory itself may change with a physics build; these properties may not (golden results: test_golden).
    config = DQNConfig(episodes=2, max_steps=20) if name == "dqn" else None

    def refine():
        session = RefinementSession(bar, DEFAULT_START, budget=PAPER_BUDGET, workers=1)
        return run_refiner(make_refiner(name, config), session, seed=0)

    result = refine()
    payload = result.to_dict()
    assert payload["objective"] == "paper" and payload["centre_trials_used"] == 0
    assert payload["robust_verification"] is None and not result.start_result.success
    assert 0 < result.trials_used <= PAPER_BUDGET
    assert result.best_result.score >= result.start_result.score
    assert result.solved == result.best_result.success and len(result.verification.trials) == 3
    if result.trials_to_first_success is not None:
        assert result.solved and result.trials_to_first_success <= result.trials_used
    payload.pop("wall_s")
    again = refine().to_dict()
    again.pop("wall_s")
    assert json.dumps(again) == json.dumps(payload)  # the same seed replays bit for bit on one machine


def test_paper_candidate_evaluation_stores_no_robust_estimate():
    evaluation, _, _ = evaluate_object("urdfs:0", workers=1)
    payload = evaluation.to_dict()
    assert evaluation.judgements == () and all("robust" not in c for c in payload["candidates"])
    assert payload["objective"] == "paper"
    # The paper objective judges by the N trials: judging only some candidates changes nothing.
    for judging in (Judging.UNTIL_SUCCESS, Judging.UNTIL_SUCCESS_AND_FAILURE):
        until, _, _ = evaluate_object("urdfs:0", workers=1, judging=judging, order_rng=np.random.default_rng(0))
        assert until.judgements == () and until.to_dict()["candidates"] == payload["candidates"]
        assert until.object_class is evaluation.object_class


def test_objectives_registry_names_every_objective():
    assert set(OBJECTIVES) == {"paper", "robust"} and all(e.description for e in OBJECTIVES.values())
    assert make_objective("robust") == RobustObjective(RobustConfig())
    assert make_objective("paper", trials=1, stop_score=0.9) == PaperObjective(1, 0.9)
    with pytest.raises(ValueError, match="paper, robust"):
        make_objective("strict")


def test_robust_session_charges_simulated_samples_and_revisits_are_free(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=40, objective=RobustObjective(SMALL))
    good = GraspRect(320, 240, 90, 50)
    first = session.evaluate(good)
    search = estimate_robust(bar, good, SMALL)  # a robust success on the search's samples: confirmed
    block = confirmation_first_sample(good, SMALL.max_samples)
    assert search.success and first.result == estimate_robust(bar, good, SMALL, 0, block)
    assert not first.cached and session.trials_used == search.samples + first.result.samples
    again = session.evaluate(good)
    assert again.cached and again.result is first.result and session.trials_used == first.trials_used
    failed = session.evaluate(DEFAULT_START)  # no robust success: no confirmation
    assert failed.result.first_sample == 0 and session.trials_used == first.trials_used + failed.result.samples
    assert session.cache.confirmations == 1
    with pytest.raises(BudgetExhaustedError):  # fewer than an estimate and its confirmation (2 × 10) left
        session.evaluate(GraspRect(300, 240, 90, 50))
    with pytest.raises(ValueError, match="budget 19: the robust objective needs at least 20 uncertainty samples"):
        RefinementSession(bar, DEFAULT_START, budget=19, objective=RobustObjective(SMALL))


def test_a_grasp_lucky_on_the_search_samples_fails_its_confirmation(bar, monkeypatch):
    # Stand-in estimates: every grasp succeeds on the search's samples (0 …) and fails on fresh ones.
    real = estimate_robust(bar, GraspRect(320, 240, 90, 50), REACHABLE)
    lucky, unlucky = real.trials, tuple(dataclasses.replace(t, success=False, score=-1.0) for t in real.trials)
    assert real.decision == "accept"  # the lucky samples alone would meet the stop rule

    def stand_in(sim, rect, config, seed, sample_offset=0, **_):
        trials = lucky if sample_offset == 0 else unlucky
        return dataclasses.replace(real, rect=rect, first_sample=sample_offset, trials=trials, simulated=len(trials))

    monkeypatch.setattr("grasprefine.objectives.robust.estimate_robust", stand_in)
    session = RefinementSession(bar, DEFAULT_START, budget=200, objective=RobustObjective(REACHABLE))
    rects = [GraspRect(320 + dx, 240, 90, 50) for dx in range(3)]
    blocks = [session.evaluate(rect).result.first_sample for rect in rects]
    assert blocks == [confirmation_first_sample(rect, REACHABLE.max_samples) for rect in rects]
    assert len(set(blocks)) == 3 and min(blocks) >= CONFIRMATION_FIRST_SAMPLE  # each grasp its own fresh block
    assert not session.solved and session.trials_to_first_success is None and session.trials_used == 60
    again = session.evaluate(rects[0])  # a revisit: the stored confirmation, nothing drawn
    assert again.cached and not again.result.success and session.cache.confirmations == 3 and session.trials_used == 60
    unconfirmed = dataclasses.replace(REACHABLE, confirm=False)
    session = RefinementSession(bar, DEFAULT_START, budget=200, objective=RobustObjective(unconfirmed))
    assert session.evaluate(rects[0]).result.first_sample == 0 and session.solved and session.trials_used == 10


def test_an_evaluation_that_asks_for_no_confirmation_gets_none_and_needs_room_for_one_estimate(bar):
    good = GraspRect(320, 240, 90, 50)
    search = estimate_robust(bar, good, SMALL)
    assert search.success  # confirmed when the evaluation asks (the test above)
    session = RefinementSession(bar, DEFAULT_START, budget=25, objective=RobustObjective(SMALL))
    first = session.evaluate(good, confirm=False)
    assert first.result == search and session.cache.confirmations == 0 and session.trials_used == search.samples
    again = session.evaluate(good)  # a revisit returns what was stored, confirmed or not
    assert again.cached and again.result is first.result and session.cache.confirmations == 0
    left = session.remaining
    assert SMALL.max_samples <= left < SMALL.max_evaluation_samples  # room for an estimate, not its confirmation
    with pytest.raises(BudgetExhaustedError):
        session.evaluate(GraspRect(300, 240, 90, 50))
    session.evaluate(GraspRect(300, 240, 90, 50), confirm=False)
    assert session.trials_used <= 25 and session.cache.confirmations == 0


def test_a_grasps_confirmation_block_is_its_own_whenever_it_is_asked_for():
    rect = GraspRect(320.25, 240.0, 90.0, 50.0)
    assert confirmation_first_sample(rect, 50) == confirmation_first_sample(GraspRect(320.25, 240, 90, 50), 50)
    blocks = {confirmation_first_sample(GraspRect(320 + 0.5 * i, 240, 90, 50), 50) for i in range(100)}
    assert len(blocks) == 100 and all(
        b >= CONFIRMATION_FIRST_SAMPLE and (b - CONFIRMATION_FIRST_SAMPLE) % 50 == 0 for b in blocks
    )


def test_robust_stop_rule_is_a_confident_robust_success_whatever_the_stop_score(bar):
    good = GraspRect(320, 240, 90, 50)
    confident = estimate_robust(bar, good)  # default settings: no failure in 35 samples is an accept
    short = estimate_robust(bar, good, SMALL)  # 10/10: a robust success, but the interval still holds p*
    bad = estimate_robust(bar, DEFAULT_START, SMALL)
    objective = RobustObjective(SMALL)  # the stop rule reads the estimate's own decision, not these settings
    assert confident.decision == "accept" and objective.meets_stop(confident)
    assert short.success and short.decision == "undecided" and not objective.meets_stop(short)
    assert not bad.success and not objective.meets_stop(bad)
    perfect_but_short = dataclasses.replace(short, trials=tuple(dataclasses.replace(t, score=1) for t in short.trials))
    assert objective.rank(confident) > objective.rank(perfect_but_short)  # confident first, whatever the scores


def test_centre_phase_climbs_on_fixed_samples_keeps_to_its_budget_and_confirms_where_it_ends(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=200, objective=RobustObjective(REACHABLE))
    session.evaluate(GraspRect(320, 247, 72, 44))  # near the edge of the success region
    result = centre(session.objective, session.context, session.lattice(), session.best, session.cache)
    assert result.trials_used <= REACHABLE.centre_budget
    assert (result.climbed.successes, result.climbed.mean_score) >= (result.start.successes, result.start.mean_score)
    assert result.climbed.samples == result.start.samples == REACHABLE.centre_samples
    assert (result.moves == 0) == (result.climbed.rect == result.start.rect)
    if result.moves:
        assert result.confirmation.first_sample == confirmation_first_sample(result.climbed.rect, 10)
        kept = session.meets_stop(result.confirmation)
        assert result.best is (result.confirmation if kept else session.best)
        assert result.kept_moves == (result.moves if kept else 0)
    else:
        assert result.confirmation is None and result.best is session.best


@pytest.mark.parametrize("name", ["cem", "random"])
def test_robust_refinement_is_deterministic_by_seed(bar, name):
    def run() -> dict:
        session = RefinementSession(bar, DEFAULT_START, budget=300, objective=RobustObjective(REACHABLE))
        result = run_refiner(make_refiner(name), session, seed=3).to_dict()
        result.pop("wall_s")
        return result

    first = run()
    assert first == run()
    assert first["objective"] == "robust" and first["robust_verification"]["samples"] == REACHABLE.verify_samples
    assert first["trials_used"] <= 300 and first["centre_trials_used"] <= REACHABLE.centre_budget


def test_a_robust_refinement_that_meets_the_stop_rule_is_centred_and_verified_on_fresh_samples(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=600, objective=RobustObjective(REACHABLE))
    result = run_refiner(make_refiner("cem"), session, seed=3)
    assert result.solved and session.meets_stop(result.best_result)  # the returned grasp is confident
    assert 0 < result.centre_trials_used <= REACHABLE.centre_budget and result.trials_used <= 600
    assert result.best_result.first_sample == confirmation_first_sample(result.best, REACHABLE.max_samples)
    assert result.verification.first_sample == VERIFICATION_FIRST_SAMPLE and result.verified_success


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFINERS))
def test_every_refiner_ends_inside_the_robust_success_region_of_the_bar(bar, name):
    # Start 15 px off the bar's centre line and 30° off perpendicular; default estimator, K_v = 50 fresh samples.
    session = RefinementSession(bar, DEFAULT_START, budget=9000, objective=RobustObjective())
    with contextlib.ExitStack() as stack:
        if name == "learned":  # no model ships for robust success in the paper world: it says so, and searches
            stack.enter_context(pytest.warns(ObjectiveMismatchWarning, match="no learned model ships"))
        if name == "cross-dqn":  # nor a cross-object DQN: it uses the realistic world's, and says so
            stack.enter_context(pytest.warns(ObjectiveMismatchWarning, match="no cross-object DQN ships"))
        result = run_refiner(make_refiner(name), session, seed=0)
    verification = result.verification
    assert not result.start_result.success and result.solved
    assert verification.samples == 50 and verification.first_sample == VERIFICATION_FIRST_SAMPLE
    assert verification.p >= 0.9 and result.verified_success
    assert result.trials_used <= 9000 and result.centre_trials_used <= session.objective.config.centre_budget


def test_run_config_reads_the_objective_and_the_robust_table(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('objective = "robust"\nbudget = 600\n\n[robust]\ntarget_p = 0.8\ncentre_budget = 0\n')
    config = load_config(path)
    assert config.objective == "robust" and config.robust.target_p == 0.8 and config.robust.centre_budget == 0
    assert config.to_dict()["robust"]["target_p"] == 0.8 and RunConfig().objective == "paper"
    with pytest.raises(ValueError, match="objective"):
        RunConfig(objective="strict")
    with pytest.raises(ValueError, match="budget 30: the robust objective needs at least 100 uncertainty samples"):
        RunConfig(objective="robust", budget=30)


def test_robust_run_stores_candidate_estimates_and_the_robust_verification(tmp_path):
    robust = {"max_samples": 10, "min_samples": 5, "verify_samples": 10, "centre_budget": 20, "centre_samples": 5}
    config = load_config(
        None, objects=1, refiners=("cem",), refine="failed", budget=60, objective="robust", robust=robust
    )
    lines = []
    run_experiment(config, tmp_path, workers=1, echo=lines.append)
    with open_run(tmp_path) as run:
        candidates = run.store.read(CandidateRow)
        refinements = run.store.read(RefinementRow)
        fresh = run.store.read(VerificationTrialRow)
        (evaluated,) = run.store.read(ObjectRow)
        summary = RunSummary.load(run)
    # The budget is counted in the objective's unit wherever it is shown.
    assert refinements and any("uncertainty samples used" in line for line in lines)
    assert "median simulated uncertainty samples used" in summary.rescue_table().headers
    assert "median uncertainty samples used (all refinements)" in summary.comparison_table().headers
    assert candidates and all(1 <= c.robust_samples <= 10 and c.robust_p is not None for c in candidates)
    assert evaluated.seconds_judge > 0  # the robust estimates, beyond the candidates' 3 trials, timed and reported
    stages = dict(summary.stage_table().rows)
    assert stages["the objective's judging of the candidates (robust: their estimates)"] == pytest.approx(
        evaluated.seconds_judge
    )
    for row in refinements:
        assert row.objective == "robust" and row.verify_samples == 10 and len(fresh) == 10
        assert row.verify_p == row.verify_successes / 10 and row.verify_ci_low <= row.verify_p <= row.verify_ci_high
        assert row.verified_success == (row.verify_p >= 0.9)


def test_robust_candidate_evaluation_classifies_by_robust_success(bar):
    evaluation, _, _ = evaluate_object(DEFAULT_OBJECT, workers=1, objective=RobustObjective(SMALL))
    assert len(evaluation.judgements) == len(evaluation.results) == len(evaluation.candidates)
    graspable = any(e.success for e in evaluation.judgements)
    assert evaluation.object_class is (ObjectClass.GRASPABLE if graspable else ObjectClass.UNGRASPABLE_GEOMETRY)
    payload = evaluation.to_dict()
    assert payload["objective"] == "robust" and all("robust" in c for c in payload["candidates"])


def test_judging_until_the_first_success_keeps_the_class_and_every_estimate_it_makes(bar):
    objective = RobustObjective(SMALL)
    every, _, _ = evaluate_object(DEFAULT_OBJECT, workers=1, objective=objective)
    until, _, _ = evaluate_object(DEFAULT_OBJECT, workers=1, objective=objective, judging=Judging.UNTIL_SUCCESS)
    order = judging_order(every.results)
    first = next(k for k, i in enumerate(order) if every.judgements[i].success)
    assert first < len(order) - 1  # candidates are left after the first success: the rule has something to skip
    judged = [i for i, judgement in enumerate(until.judgements) if judgement is not None]
    assert sorted(judged) == sorted(order[: first + 1])
    assert [until.judgements[i].to_dict() for i in judged] == [every.judgements[i].to_dict() for i in judged]
    assert until.object_class is every.object_class is ObjectClass.GRASPABLE
    assert until.best_index in judged
    payload = until.to_dict()["candidates"]
    assert [i for i, c in enumerate(payload) if "robust" in c] == judged
    # Until a success and a failure: the drawn order's prefix up to the first point where both were seen.
    both, _, _ = evaluate_object(
        DEFAULT_OBJECT,
        workers=1,
        objective=objective,
        judging=Judging.UNTIL_SUCCESS_AND_FAILURE,
        order_rng=np.random.default_rng(2),
    )
    drawn = drawn_order(len(every.results), np.random.default_rng(2))
    seen = [every.judgements[i].success for i in drawn]
    enough = next(k for k in range(len(seen)) if True in seen[: k + 1] and False in seen[: k + 1])
    assert enough < len(drawn) - 1  # the rule has candidates to skip
    judged = [i for i, judgement in enumerate(both.judgements) if judgement is not None]
    assert sorted(judged) == sorted(drawn[: enough + 1]) and both.judged_order == tuple(drawn[: enough + 1])
    assert [both.judgements[i].to_dict() for i in judged] == [every.judgements[i].to_dict() for i in judged]
    assert both.object_class is every.object_class


ROBUST_RUN = {"max_samples": 10, "min_samples": 5, "verify_samples": 10, "centre_budget": 20, "centre_samples": 5}
"""A cheap robust estimator for the runs below."""
ROBUST_RUN_P = RobustConfig().target_p
"""Its target: a candidate is a robust success when its point estimate reaches it."""


def _robust_run(folder, **settings) -> tuple[list[str], list[ObjectRow], list[CandidateRow], list[RefinementRow]]:
    """A one-object robust run with CEM at 60 samples: its progress lines and its object, candidate and
    refinement rows."""
    cheap = {"objects": 1, "refiners": ("cem",), "budget": 60, "objective": "robust", "robust": ROBUST_RUN}
    config = load_config(None, **cheap, **settings)
    lines = []
    run_experiment(config, folder, workers=1, echo=lines.append)
    with open_run(folder) as run:
        return lines, run.store.read(ObjectRow), run.store.read(CandidateRow), run.store.read(RefinementRow)


def test_a_run_that_refines_the_ungraspable_judges_candidates_until_the_first_success(tmp_path):
    lines, (until,), until_candidates, _ = _robust_run(tmp_path / "until", sample_seed=5)
    _, (every,), every_candidates, _ = _robust_run(tmp_path / "every", sample_seed=5, judge_every_candidate=True)
    assert until.object_class == every.object_class == "graspable"
    estimated = [c.idx for c in until_candidates if c.robust_p is not None]
    assert len(estimated) == 1 < len(until_candidates)  # its first candidate in the N-trial order succeeded
    (judged,) = estimated
    assert until_candidates[judged] == every_candidates[judged]
    assert all(c.robust_samples is None for c in until_candidates if c.idx != judged)
    assert all(c.robust_samples is not None for c in every_candidates)
    assert all(c.success == e.success for c, e in zip(until_candidates, every_candidates, strict=True))
    assert any(f"(1 of {len(until_candidates)} estimated, as many as the run needs)" in line for line in lines)
    left = len(until_candidates) - 1
    assert RunSummary.read(tmp_path / "until").unjudged_candidates == left
    assert RunSummary.read(tmp_path / "every").unjudged_candidates == 0
    note = f"{left:,} candidates after a success were left without an estimate"
    assert note in write_report(tmp_path / "until")[0].read_text()
    assert "until one succeeded" not in write_report(tmp_path / "every")[0].read_text()
    # A run that refines failed candidates of graspable objects judges them in the drawn order until one has
    # succeeded and one failed, and starts from that first failure.
    _, (failed,), failed_candidates, refinements = _robust_run(tmp_path / "failed", sample_seed=5, refine="failed")
    config = RunSummary.read(tmp_path / "failed").config
    drawn = drawn_order(len(failed_candidates), object_rng(config, failed.name, START_DRAW))
    robust = {c.idx: c.robust_p >= ROBUST_RUN_P for c in failed_candidates if c.robust_p is not None}
    assert list(robust) == sorted(drawn[: len(robust)])  # a prefix of the drawn order was judged
    prefix = [robust[i] for i in drawn[: len(robust)]]
    assert True in prefix and False in prefix and not (True in prefix[:-1] and False in prefix[:-1])
    start = next(i for i in drawn if not robust[i])
    (refined,) = refinements
    assert (refined.start_x, refined.start_y) == (failed_candidates[start].x, failed_candidates[start].y)
    assert failed.object_class == "graspable" and len(robust) < len(failed_candidates)
    report = write_report(tmp_path / "failed")[0].read_text()
    assert "until one had succeeded and one failed" in report and "until one succeeded (" not in report


def test_an_ungraspable_object_is_judged_and_refined_alike_either_way(tmp_path):
    _, (until,), until_candidates, until_refinements = _robust_run(tmp_path / "until")
    _, (every,), every_candidates, every_refinements = _robust_run(tmp_path / "every", judge_every_candidate=True)
    assert until.object_class == every.object_class == "ungraspable_geometry"
    assert until_candidates == every_candidates and all(c.robust_samples for c in until_candidates)
    (refined,), (again,) = until_refinements, every_refinements
    assert dataclasses.replace(refined, wall_s=0.0) == dataclasses.replace(again, wall_s=0.0)


def test_a_run_saved_before_judging_until_the_first_success_resumes_judging_every_candidate():
    saved = RunConfig(objective="robust").to_dict()
    assert saved["judge_every_candidate"] is False and not config_from_dict(saved).judge_every_candidate
    del saved["judge_every_candidate"]
    assert config_from_dict(saved).judge_every_candidate  # what a run saved without the setting did


@pytest.mark.parametrize(("setting", "other"), [("confirm", "centre"), ("centre", "confirm")])
def test_a_run_saved_before_a_learned_refiners_setting_resumes_as_it_ran(setting, other):
    saved = RunConfig(objective="robust").to_dict()
    assert saved["learned"][setting] is False
    assert not getattr(config_from_dict(saved).refiner_config("learned"), setting)
    del saved["learned"][setting]
    resumed = config_from_dict(saved).refiner_config("learned")
    assert getattr(resumed, setting)  # its search confirmed, or was centred, then
    assert not getattr(resumed, other)  # a setting the run saved keeps its saved value
    assert getattr(run_config({"learned": {setting: True}}).refiner_config("learned"), setting)  # a TOML file's


def test_grasp_cli_reports_robust_success():
    args = [
        "grasp",
        "--world",
        "paper",
        DEFAULT_OBJECT,
        "--rect",
        "320",
        "240",
        "90",
        "50",
        "--robust",
        "12",
        "--seed",
        "1",
        "--json",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    robust = json.loads(result.output)["robust"]
    assert set(robust) == {"samples", "successes", "p", "ci", "mean_score"}
    assert 10 <= robust["samples"] <= 12 and robust["p"] == robust["successes"] / robust["samples"]
    assert robust["ci"][0] <= robust["p"] <= robust["ci"][1]


@pytest.mark.parametrize("command", ["evaluate", "refine", "demo"])
def test_an_unknown_objective_is_one_error_line(command, tmp_path):
    args = {
        "evaluate": ["evaluate", DEFAULT_OBJECT],
        "refine": ["refine", DEFAULT_OBJECT, "--rect", "320", "255", "60", "40"],
        "demo": ["demo", "--out", str(tmp_path)],
    }[command]
    result = CliRunner().invoke(app, [*args, "--objective", "strict"])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == ["error: --objective 'strict': choose one of paper, robust"]


def test_run_cli_refuses_an_unknown_objective(tmp_path):
    result = CliRunner().invoke(app, ["run", "--out", str(tmp_path), "--objective", "strict"])
    assert result.exit_code == 2 and result.output.strip().splitlines() == [
        "error: --objective 'strict': choose one of paper, robust"
    ]


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"nosuch": 1}, "objective_settings\\['nosuch'\\] must be a registered objective's settings"),
        ({"robust": 1}, "objective_settings\\['robust'\\] must be a RobustConfig"),
    ],
)
def test_objective_settings_are_checked_when_a_run_config_is_made(settings, message):
    # Saved unchecked, they would be written to config.json and then refused on resume.
    with pytest.raises(ValueError, match=message):
        RunConfig(objective_settings=settings)
