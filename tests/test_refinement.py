"""Refinement: the lattice, the cache and budget, the refiner registry, and every refiner on a failed grasp."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from grasprefine.agents import (
    REFINERS,
    CEMConfig,
    DQNConfig,
    LearnedConfig,
    make_refiner,
    parse_refiner_budget,
    run_refiner,
)
from grasprefine.agents.base import EpisodeLog
from grasprefine.agents.baselines import CEMRefiner, HillClimbConfig, HillClimbRefiner, RandomWalkConfig
from grasprefine.agents.cem_screen import CEMThenScreenConfig, CEMThenScreenRefiner
from grasprefine.agents.learned import ObjectiveMismatchWarning
from grasprefine.agents.screen import ScreenConfig, ScreenRefiner
from grasprefine.cli import app
from grasprefine.envs import DEFAULT_OBJECT, DEFAULT_START
from grasprefine.objectives.paper import PaperObjective, ResultCache, cache_key
from grasprefine.objectives.robust import RobustConfig, RobustObjective
from grasprefine.plots import refinement_figure, verdict_colour
from grasprefine.refinement import (
    ACTION_DELTAS,
    ACTION_NAMES,
    MOVES,
    STEP,
    Action,
    BudgetExhaustedError,
    Evaluation,
    GraspLattice,
    RefinementSession,
)
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect, GraspResult, Outcome, TrialResult, WorldGrasp
from grasprefine.viz import OUTCOME_COLOURS


@pytest.fixture(scope="module")
def bar() -> GraspSimulator:
    return GraspSimulator(DEFAULT_OBJECT)


def test_actions_are_the_papers_table_one():
    table = [
        (+1, 0, 0, 0),
        (-1, 0, 0, 0),
        (0, +1, 0, 0),
        (0, -1, 0, 0),
        (0, 0, +2, 0),
        (0, 0, -2, 0),
        (0, 0, 0, +2),
        (0, 0, 0, -2),
        (0, 0, 0, 0),
    ]
    assert (ACTION_DELTAS * STEP).tolist() == [list(map(float, row)) for row in table]
    assert len(Action) == len(ACTION_NAMES) == len(ACTION_DELTAS) == 9 and ACTION_NAMES[Action.NO_OP] == "no-op"
    assert not ACTION_DELTAS[Action.NO_OP].any() and all(ACTION_DELTAS[m].any() for m in MOVES) and len(MOVES) == 8


def test_states_are_clipped_to_the_image_and_the_opening():
    lattice = GraspLattice(GraspRect(1.0, 478.5, 0.0, 10.0), (640, 480), min_width_px=6.0, max_width_px=14.0)
    state = np.zeros(4, dtype=np.int64)
    for action in (Action.X_MINUS,) * 2 + (Action.Y_PLUS,) * 2 + (Action.W_MINUS,) * 3:
        state = lattice.step(state, action)
    rect = lattice.rect(state)
    assert rect.x == 0.0 and rect.y == 479.5 and rect.w == 6.0
    for _ in range(10):
        state = lattice.step(state, Action.W_PLUS)
    assert lattice.rect(state).w == 14.0
    turned = state.copy()
    for _ in range(90):  # 90 × 2° = a half turn: the same closing axis
        turned = lattice.step(turned, Action.THETA_PLUS)
    assert lattice.rect(turned) == lattice.rect(state)


def test_cached_answer_equals_a_fresh_simulation(bar, tmp_path):
    rect = GraspRect(320.0, 242.0, 84.0, 50.0)
    path = tmp_path / "cache.sqlite"
    session = RefinementSession(bar, DEFAULT_START, cache=ResultCache(path))
    first = session.evaluate(rect)
    again = session.evaluate(rect)
    assert not first.cached and again.cached and again.result == first.result
    assert session.trials_used == 3 and session.cache_hits == 1
    fresh = GraspSimulator(DEFAULT_OBJECT).evaluate(rect, trials=3, seed=0, force=True)
    assert fresh == first.result
    reopened = ResultCache(path)
    key = cache_key(bar.name, rect, 3, 0, 0, bar.config.digest)
    assert reopened.get(key) == fresh and reopened.hits == 1


def test_budget_counts_simulated_trials_and_cache_hits_are_free(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=6)
    a, b, c = GraspRect(320, 250, 70, 44), GraspRect(320, 248, 72, 44), GraspRect(320, 246, 74, 44)
    session.evaluate(a)
    session.evaluate(b)
    session.evaluate(a)
    assert session.trials_used == 6 and session.evaluations == 3 and session.remaining == 0
    with pytest.raises(BudgetExhaustedError):
        session.evaluate(c)
    assert session.evaluate(b).cached


def test_a_look_is_charged_cached_and_never_an_evaluation(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=6)
    a, b = GraspRect(320, 250, 70, 44), GraspRect(320, 240, 90, 44)
    look_a, look_b = session.screen([a, b])
    assert session.trials_used == 2 and session.evaluations == 0 and session.best is None and not session.history
    assert look_b.success and session.trials_to_first_success is None and not session.solved  # a look is no success
    assert len(look_a.trials) == 1 and session.screen([a]) == [look_a] and session.trials_used == 2  # cached
    assert session.evaluate(a).result.trials[0] == look_a.trials[0]  # trial 0 of the grasp's N trials
    with pytest.raises(BudgetExhaustedError):
        session.screen([GraspRect(320, 240, angle, 44) for angle in (0, 10, 20)])
    assert session.trials_used == 6  # the 3 trials of a's evaluation, then the looks that fit: one


def test_a_robust_look_is_the_first_sample_of_the_grasps_later_estimate(bar):
    small = RobustConfig(max_samples=10, min_samples=5, batch=5, verify_samples=10, centre_budget=0)
    session = RefinementSession(bar, DEFAULT_START, budget=100, objective=RobustObjective(small))
    (look,) = session.screen([DEFAULT_START])
    assert look.samples == 1 and session.trials_used == 1
    estimate = session.evaluate(DEFAULT_START).result
    assert not estimate.success and estimate.trials[0] == look.trials[0]
    assert session.trials_used == estimate.samples  # its first sample came from the look, not simulated again


def test_the_screen_refiners_looks_leave_room_for_evaluations_at_a_small_budget(bar):
    small = RobustConfig(max_samples=10, min_samples=5, batch=5, verify_samples=10, centre_budget=0)
    session = RefinementSession(bar, DEFAULT_START, budget=120, objective=RobustObjective(small))
    looked, screen = [], session.screen
    session.screen = lambda rects, samples: looked.append((session.remaining, len(rects))) or screen(rects, samples)
    result = run_refiner(ScreenRefiner(), session, seed=0, verify=False)
    ((left, looks),) = looked  # one screen, after the start's evaluation; room kept for two of 20 samples each
    assert looks == min(int(0.65 * 120), left - 2 * session.objective.min_budget) < 648
    assert len(result.history) >= 3  # evaluations beyond the start's


def test_the_screen_refiner_looks_over_a_grid_on_the_object_and_evaluates_the_best_looks_first(bar):
    config = ScreenConfig(radius=0.0, angle_step=45.0, openings=(40.0, 60.0))
    session = RefinementSession(bar, DEFAULT_START, budget=PaperObjective.default_budget)
    refiner = ScreenRefiner(config)
    grid = refiner.grid(session)
    rows, cols = np.nonzero(bar.image.mask)
    assert len(grid) == 4 * 2 and {(g.x, g.y) for g in grid} == {(cols.mean() + 0.5, rows.mean() + 0.5)}
    assert sorted({g.theta for g in grid}) == [-90.0, -45.0, 0.0, 45.0] and {g.w for g in grid} == {40.0, 60.0}
    result = run_refiner(refiner, session, seed=0)
    looks = RefinementSession(bar, DEFAULT_START).screen(grid)
    best_first = [grid[i].as_tuple() for i in sorted(range(8), key=lambda i: looks[i].score, reverse=True)]
    evaluated = [rect for rect, _, _ in result.history[1:]]  # after the start's own evaluation
    assert evaluated == best_first[: len(evaluated)] and result.solved and result.verified_success
    assert result.trials_used == 3 + 8 + 3 * len(evaluated)  # the start, the looks, the evaluations
    assert result.look_spans == ((3, 11, 8),)  # after the start's 3 trials, 8 looks of one trial each
    curve = refinement_figure(result, bar).axes[0]
    (span,) = [patch for patch in curve.patches if patch.get_gid() == "looks"]
    assert span.get_label() == "cheap looks (8 grasps, 8 trials)" and span.get_x() == 3 and span.get_width() == 8


def test_limited_caps_the_budget_for_a_block_and_restores_it(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=12)
    grasps = [GraspRect(320, 250 - 2 * i, 70, 44) for i in range(6)]
    with session.limited(6):
        assert session.budget == 6 and session.remaining == 6
        for grasp in grasps:  # the third does not fit: the block ends there
            session.evaluate(grasp)
    assert session.trials_used == 6 and session.evaluations == 2 and session.budget == 12
    with pytest.raises(BudgetExhaustedError), session.limited(100):  # the session's own budget is the lower one
        for grasp in grasps[2:]:
            session.evaluate(grasp)
    assert session.trials_used == 12 and session.budget == 12
    with session.limited(None):
        assert session.budget == 12
    with pytest.raises(RuntimeError), session.limited(3):
        raise RuntimeError("a stage failed")
    assert session.budget == 12
    with pytest.raises(ValueError, match="count of trials"), session.limited(-1):
        pass
    unlimited = RefinementSession(bar, DEFAULT_START)
    with unlimited.limited(3):
        for grasp in grasps:
            unlimited.evaluate(grasp)
    assert unlimited.trials_used == 3 and unlimited.budget is None


def test_cem_screen_hands_the_rest_of_the_budget_to_the_screen_only_where_cem_has_not_succeeded(bar):
    budget = 300

    def refine(refiner):
        session = RefinementSession(bar, DEFAULT_START, budget=budget)
        looked, screen = [], session.screen
        session.screen = lambda rects, samples: (
            looked.append((session.trials_used, len(rects))) or screen(rects, samples)
        )
        return run_refiner(refiner, session, seed=0), looked

    # CEM kept within a pixel of the failing start: it spends its 15 trials (the start's 3 and four grasps'),
    # then the screen looks over the bar, at most 65 % of the 285 trials left, and rescues it.
    stuck = CEMConfig(initial_std=(0.5, 0.5, 0.5, 0.5), min_std=(0.5, 0.5, 0.5, 0.5))
    result, looked = refine(CEMThenScreenRefiner(CEMThenScreenConfig(cem=stuck, cem_share=0.05)))
    assert looked == [(15, int(0.65 * 285))] and result.solved and result.verified_success
    assert result.trials_to_first_success > 15  # no success before the screen
    # The default CEM rescues the bar within its half: no look, the same search as CEM's alone.
    result, looked = refine(CEMThenScreenRefiner())
    alone, _ = refine(CEMRefiner())
    assert looked == [] and result.solved and result.history == alone.history
    # Without the early stop the screen runs after CEM's half whatever CEM found.
    result, looked = refine(CEMThenScreenRefiner(CEMThenScreenConfig(early_stop=False)))
    assert [spent for spent, _ in looked] == [budget // 2] and result.solved  # CEM's 150 trials spent, 3 each
    config = CEMThenScreenConfig(cem=CEMConfig(early_stop=True), early_stop=False)
    assert not config.cem.early_stop and not config.screen.early_stop  # the stages stop as the whole does
    with pytest.raises(ValueError, match="cem_share"):
        CEMThenScreenConfig(cem_share=1.0)
    with pytest.raises(ValueError, match=r"needs cem\.iterations"):
        run_refiner(CEMThenScreenRefiner(), RefinementSession(bar, DEFAULT_START), seed=0)


def test_dqn_is_reproducible_by_seed(bar):
    config = DQNConfig(episodes=2, max_steps=20)  # learning starts at the 32nd step, in episode 2

    def run(seed):
        session = RefinementSession(bar, DEFAULT_START, budget=PaperObjective.default_budget)
        result = run_refiner(make_refiner("dqn", config), session, seed=seed).to_dict()
        result.pop("wall_s")
        return result

    first = run(1)
    assert first == run(1)
    assert len(first["episode_rewards"]) == len(first["episode_td_losses"]) == len(first["episode_epsilons"]) == 2
    assert first["episode_epsilons"][0] == 1.0 and first["episode_epsilons"][1] == pytest.approx(0.999**20)
    assert first["episode_td_losses"][0] is None and first["episode_td_losses"][1] > 0.0


def test_a_result_dates_every_evaluation_and_episode_end_in_trials_and_the_figure_plots_them(bar):
    config = DQNConfig(episodes=3, max_steps=8, early_stop=False)
    session = RefinementSession(bar, DEFAULT_START, budget=PaperObjective.default_budget)
    result = run_refiner(make_refiner("dqn", config), session, seed=0)
    spent = result.history_trials
    assert len(spent) == len(result.history) == result.evaluations and spent[-1] == result.trials_used
    steps = np.diff([0, *spent])
    assert set(steps) <= {0, 3} and sum(steps == 0) == result.cache_hits  # N = 3 trials, or a cache hit
    assert len(result.episode_ends) == len(result.episode_rewards) == 3
    assert list(result.episode_ends) == sorted(result.episode_ends) and result.episode_ends[-1] == result.trials_used
    curve = refinement_figure(result, bar).axes[0]
    markers = [line for line in curve.get_lines() if line.get_label().startswith("evaluated grasp")]
    assert sorted(x for line in markers for x in line.get_xdata()) == sorted(spent)
    assert [line.get_xdata()[0] for line in curve.get_lines() if line.get_gid() == "episode end"] == list(
        result.episode_ends
    )
    # The axis counts in the unit of the result's objective's budget.
    assert curve.get_xlabel() == "simulated trials spent by the search"
    robust = refinement_figure(dataclasses.replace(result, objective="robust"), bar).axes[0]
    assert robust.get_xlabel() == "simulated uncertainty samples spent by the search"


def test_a_grasp_is_drawn_in_the_colour_of_its_verdict_and_how_it_held_or_failed():
    def trial(outcome, score):
        success = outcome in (Outcome.LIFTED_STABLE, Outcome.LIFTED_ROTATED)
        return TrialResult(success, outcome, 0.0, score, 0.1, 0.1, 0.02, True)

    stable, rotated = trial(Outcome.LIFTED_STABLE, 0.99), trial(Outcome.LIFTED_ROTATED, 0.8)
    dropped, pushed = trial(Outcome.DROPPED, -0.5), trial(Outcome.NO_LIFT, -1.0)
    rect, world = GraspRect(320, 240, 0, 40), WorldGrasp((0.0, 0.0, 0.02), 0.0, 0.04, 0.1, False, 0.04, 0.0)
    assert verdict_colour(GraspResult(rect, world, (stable, stable))) == OUTCOME_COLOURS[Outcome.LIFTED_STABLE]
    assert verdict_colour(GraspResult(rect, world, (stable, rotated))) == OUTCOME_COLOURS[Outcome.LIFTED_ROTATED]
    assert verdict_colour(GraspResult(rect, world, (stable, dropped, pushed))) == OUTCOME_COLOURS[Outcome.NO_LIFT]
    # A robust success (p̂ at the target or above) with a failed sample among them is drawn as the success it is.
    robust = SimpleNamespace(success=True, trials=(stable,) * 9 + (pushed,))
    assert verdict_colour(robust) == OUTCOME_COLOURS[Outcome.LIFTED_STABLE]


@pytest.mark.parametrize("name", sorted(REFINERS))
def test_every_refiner_rescues_the_failed_bar_grasp(bar, name):
    # Start 15 px off the bar's centre line and 30° off perpendicular: it fails.
    session = RefinementSession(bar, DEFAULT_START, budget=PaperObjective.default_budget)
    with contextlib.ExitStack() as stack:
        if name == "cross-dqn":  # no cross-object DQN ships for the paper world: it uses the realistic one's
            stack.enter_context(pytest.warns(ObjectiveMismatchWarning, match="no cross-object DQN ships"))
        result = run_refiner(make_refiner(name), session, seed=0)
    assert not result.start_result.success
    assert result.best_result.success and result.verified_success
    assert result.trials_used <= PaperObjective.default_budget
    assert result.trials_to_first_success is not None and result.trials_to_first_success <= result.trials_used
    assert result.verification.trials[0].seed == 0 and result.verification != result.best_result  # fresh trials


@pytest.mark.parametrize("name", ["cem", "learned"])
def test_progress_follows_the_budget_through_search_finish_and_verification(bar, name):
    seen = []
    session = RefinementSession(
        bar,
        DEFAULT_START,
        budget=PaperObjective.default_budget,
        progress=lambda stage, s: seen.append((stage, s.trials_used, s.solved)),
    )
    result = run_refiner(make_refiner(name), session, seed=0)
    assert result.solved  # so that the finish, where the refiner has one, is called
    stages = [stage for stage, _, _ in seen]
    searched = stages.count("search")
    finish = ["finish"] if make_refiner(name).finishes else []  # the learned refiner's search is not finished
    assert searched >= 2 and stages == ["search"] * searched + finish + ["verification"]
    spent = [used for stage, used, _ in seen if stage == "search"]
    assert spent[0] == len(result.start_result.trials) and spent == sorted(spent) and spent[-1] == result.trials_used
    assert seen[-1] == ("verification", result.trials_used, True)


def test_refine_cli_prints_json_draws_the_figure_and_keeps_the_result(tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "refine",
            DEFAULT_OBJECT,
            "--rect",
            "320",
            "255",
            "60",
            "40",
            "--refiner",
            "cem",
            "--json",
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    for key in (
        "start",
        "best",
        "verified_success",
        "trials_used",
        "trials_to_first_success",
        "episode_rewards",
        "cache_hits",
    ):
        assert key in payload
    assert payload["verified_success"] is True and math.isfinite(payload["best_score"])
    assert payload["refiner_settings"] == json.loads(json.dumps(dataclasses.asdict(CEMConfig())))  # every setting
    assert (tmp_path / "refinement.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "refinement.json").read_text()) == payload  # kept to compare refinements later


@pytest.mark.parametrize(
    ("config", "field", "value"),
    [
        (CEMConfig, "samples", 0),
        (CEMConfig, "iterations", 0),
        (CEMConfig, "elite_fraction", 2.0),
        (CEMConfig, "smoothing", 0.0),
        (CEMConfig, "min_std", (1.0, 1.0, 0.0, 1.0)),
        (CEMConfig, "initial_std", (math.inf, 8.0, 15.0, 8.0)),
        (LearnedConfig, "elite_fraction", math.nan),
        (LearnedConfig, "kernel", (3.0, 3.0, -8.0, 6.0)),
        (LearnedConfig, "offset", (20.0, math.nan, 45.0, 20.0)),
        (LearnedConfig, "min_separation", -1.0),
        (DQNConfig, "learning_rate", -1.0),
        (DQNConfig, "gamma", 2.0),
        (DQNConfig, "epsilon_decay", 0.0),
        (DQNConfig, "epsilon_min", 1.5),
        (DQNConfig, "buffer_size", 0),
        (RandomWalkConfig, "episode_steps", 0),
        (HillClimbConfig, "restart_radius", (12, -1, 12, 6)),
    ],
)
def test_a_refiner_config_refuses_a_value_its_search_cannot_use(config, field, value):
    with pytest.raises(ValueError, match=field):
        config(**{field: value})


def test_unknown_refiner_and_a_wrong_config_are_refused():
    with pytest.raises(ValueError, match="unknown refiner"):
        make_refiner("genetic")
    with pytest.raises(TypeError, match="DQNConfig"):
        make_refiner("dqn", CEMConfig())


def test_a_refiner_at_a_budget_is_read_from_one_command_line_word():
    assert parse_refiner_budget("cem-screen:2000") == ("cem-screen", 2000)
    assert parse_refiner_budget("learned") == ("learned", None)
    for text, problem in (
        ("genetic:100", "no refiner 'genetic'"),
        ("cem:0", "positive whole number"),
        ("cem:1e3", "positive whole number"),
        ("cem:", "positive whole number"),
        ("cem:²", "positive whole number"),
    ):
        with pytest.raises(ValueError, match=problem):
            parse_refiner_budget(text)
    with pytest.raises(ValueError, match="write NAME:BUDGET"):
        parse_refiner_budget("cem", budget_required=True)


@pytest.mark.parametrize("name", sorted(REFINERS))
def test_registry_entries_name_their_class_config_and_description(name):
    entry = REFINERS[name]
    refiner = make_refiner(name, entry.config())
    assert type(refiner) is entry.refiner and refiner.name == name and refiner.config == entry.config()
    assert entry.description and "\n" not in entry.description and len(entry.description) <= 80


@dataclass(frozen=True)
class Point:
    """A grasp of the made-up landscape, ranked like a grasp result."""

    rect: GraspRect
    success: bool
    score: float


class RidgeSession:
    """A stand-in session over a made-up landscape in the x offset: a local peak at +20 px, a dip at +23…+25 px
    that no climb crosses, and successes from +30 px on. Evaluations are free until ``limit`` of them."""

    def __init__(self, limit: int = 3000) -> None:
        self.start = GraspRect(100.0, 100.0, 90.0, 40.0)
        self.limit, self.count, self.best = limit, 0, None

    def lattice(self) -> GraspLattice:
        return GraspLattice(self.start, (640, 480), 4.0, 120.0)

    @property
    def solved(self) -> bool:
        return self.best is not None and self.best.success

    def rank(self, result: Point) -> tuple[bool, float]:
        return (result.success, result.score)

    def evaluate(self, rect: GraspRect):
        return self.evaluate_batch([rect])[0]

    def evaluate_batch(self, rects: list[GraspRect]):
        answers = []
        for rect in rects:
            if self.count >= self.limit:
                raise BudgetExhaustedError("limit")
            self.count += 1
            dx = rect.x - self.start.x
            elsewhere = abs(rect.y - self.start.y) + abs(rect.w - self.start.w) + abs(rect.theta - self.start.theta)
            base = 0.5 - 0.01 * abs(dx - 20) if dx <= 22 else (-1.0 if dx <= 25 else 0.6 + 0.01 * (dx - 26))
            result = Point(rect, success=dx >= 30, score=base - 0.001 * elsewhere)
            self.best = result if self.best is None or self.rank(result) > self.rank(self.best) else self.best
            answers.append(Evaluation(result, cached=False, trials_used=self.count))
        return answers


def test_hill_climbing_restarts_around_its_best_grasp_and_crosses_a_dip():
    # Restarts within ±12 px of the start would climb back to the local peak at +20 px for ever.
    session = RidgeSession()
    with contextlib.suppress(BudgetExhaustedError):  # the search's end when it never crosses
        HillClimbRefiner().search(session, np.random.default_rng(0), EpisodeLog())
    assert session.solved and session.best.rect.x - session.start.x >= 30, f"stuck at {session.best.rect}"
