"""Extending grasprefine without editing it: a test module registers a toy engine (analytic outcomes, no physics),
a toy objective and a toy refiner, each in its one registry, and runs candidate evaluation, a refinement and a
whole run through them (``docs/conventions.md`` shows the same for a robot and a dataset source)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest

from grasprefine.agents import REFINERS, RefinerEntry, make_refiner, run_refiner
from grasprefine.evaluation import ObjectClass, evaluate_object
from grasprefine.objectives import (
    OBJECTIVES,
    Finish,
    Judged,
    ObjectiveEntry,
    PaperObjective,
    ResultCache,
    TrialContext,
    make_objective,
)
from grasprefine.objects import load_object
from grasprefine.pipeline import RunConfig, open_run, run_experiment
from grasprefine.refinement import RefinementSession
from grasprefine.sim import ENGINES, Engine, Perturbation, SimConfig, make_engine
from grasprefine.sim.camera import OverheadImage, camera_model
from grasprefine.sim.engine import SettleReport
from grasprefine.sim.engines import EngineEntry
from grasprefine.sim.trial import Measurement, judge
from grasprefine.store import CandidateRow, RefinementRow
from grasprefine.types import GraspRect, GraspResult, TrialResult, WorldGrasp

BAR = (0.2, 0.03, 0.03)
"""The toy world's only object: a bar along world x, metres (length, width, height)."""


class AnalyticEngine(Engine):
    """A bar drawn into the overhead image; a grasp holds when the jaws close across its middle half, within
    8 mm of its centre line, the closing axis within 30° of its width, and open wider than it (no physics)."""

    def __init__(self, obj: str, config: SimConfig | None = None, object_config: Any = None) -> None:
        self.config = config or SimConfig()
        self.object = load_object(f"box:{BAR[0]}x{BAR[1]}x{BAR[2]}")
        self.camera = camera_model(self.config.camera)
        self.settle = SettleReport(0.0, (0.0, 0.0, BAR[2] / 2), (1.0, 0.0, 0.0, 0.0))
        cols, rows = np.meshgrid(np.arange(self.camera.width) + 0.5, np.arange(self.camera.height) + 0.5)
        top = self.camera.position[2] - BAR[2]
        x = (cols - self.camera.cx) / self.camera.fx * top
        y = -(rows - self.camera.cy) / self.camera.fy * top
        mask = (np.abs(x) <= BAR[0] / 2) & (np.abs(y) <= BAR[1] / 2)
        depth = np.where(mask, top, self.camera.position[2]).astype(np.float32)
        rgb = np.where(mask[..., None], 200, 120).astype(np.uint8).repeat(3, axis=2)
        self.image = OverheadImage(rgb, depth, mask, self.camera, "analytic")
        self._min_width = BAR[1]
        self.executed = 0

    def execute(self, grasp: WorldGrasp, perturbation: Perturbation) -> TrialResult:
        self.executed += 1
        x, y, yaw = perturbation.executed(grasp)
        across = abs(math.sin(yaw)) >= math.cos(math.radians(30))
        holds = across and abs(y) <= 0.008 and abs(x) <= BAR[0] / 4 and grasp.opening > BAR[1]
        lift = self.config.trial.lift_height if holds else 0.0
        rotation = math.radians(abs(y) * 500)  # off-centre grasps turn the bar a little: 1° per 2 mm
        measured = Measurement(lift, lift, rotation, BAR[1] if holds else 0.0, holds, holds, holds)
        return judge(measured, None, perturbation, self.config.trial)


@dataclass(frozen=True)
class Majority:
    """A judgement: most of N trials succeeded."""

    result: GraspResult

    @property
    def rect(self) -> GraspRect:
        return self.result.rect

    @property
    def world(self) -> WorldGrasp:
        return self.result.world

    @property
    def trials(self) -> tuple[TrialResult, ...]:
        return self.result.trials

    @property
    def success(self) -> bool:
        return 2 * sum(t.success for t in self.trials) > len(self.trials)

    @property
    def score(self) -> float:
        return self.result.score

    def to_dict(self) -> dict[str, Any]:
        return {"successes": sum(t.success for t in self.trials), "success": self.success}


@dataclass(frozen=True)
class MajorityObjective:
    """A grasp succeeds when most of its N trials do; the first success stops a search."""

    name: ClassVar[str] = "majority"
    trials: int = 3

    @property
    def min_budget(self) -> int:
        return self.trials

    def new_cache(self) -> ResultCache:
        return ResultCache()

    def judge(self, context: TrialContext, rects: Sequence[GraspRect], cache: ResultCache, budget_left: int | None):
        # The paper objective's N trials and budget accounting, judged by a majority instead of all of them.
        paper = PaperObjective(self.trials).judge(context, rects, cache, budget_left)
        return [Judged(Majority(one.judgement), one.simulated) for one in paper]

    def screen(self, context: TrialContext, rects: Sequence[GraspRect], samples: int, cache: ResultCache, budget_left):
        paper = PaperObjective(self.trials).screen(context, rects, samples, cache, budget_left)
        return [Judged(Majority(one.judgement), one.simulated) for one in paper]

    def judge_candidates(self, context: TrialContext, results: Sequence[GraspResult]) -> tuple[Majority, ...]:
        return tuple(Majority(r) for r in results)

    def rank(self, judgement: Any) -> tuple[bool, float]:
        return (judgement.success, judgement.score)

    def meets_stop(self, judgement: Any) -> bool:
        return judgement.success

    def finish(self, context: TrialContext, lattice: Any, best: Any, cache: ResultCache) -> Finish:
        return Finish(best)

    def verify(self, context: TrialContext, rect: GraspRect, cache: ResultCache) -> Majority:
        return Majority(context.engine.evaluate(rect, self.trials, context.seed, force=True, first_trial=self.trials))

    def candidate_columns(self, judgement: Any) -> dict[str, Any]:
        return {}

    def verification_columns(self, judgement: Any) -> dict[str, Any]:
        return {}

    meaning: ClassVar[str] = "most of N trials"

    def describe(self, judgement: Any) -> str:
        return f"{sum(t.success for t in judgement.trials)}/{len(judgement.trials)} trials"

    first_success: ClassVar[str] = "a grasp succeeding in most trials"
    candidate_judging: ClassVar[str | None] = "a majority of their N trials"
    check_first_sample: ClassVar[int] = 0
    default_budget: ClassVar[int] = 300
    budget_unit: ClassVar[str] = "trials"
    default_refiners: ClassVar[tuple[str, ...]] = ("sweep",)
    stop_rule: ClassVar[str] = "the first grasp succeeding in most trials"


@dataclass(frozen=True)
class SweepConfig:
    """The toy refiner's settings: how far it sweeps across the bar, pixels."""

    reach_px: int = 20


class SweepRefiner:
    """Turns the grasp across the bar and sweeps its centre over ``reach_px`` pixels either side, one pixel a
    step, to the end (the session keeps the best grasp)."""

    name: ClassVar[str] = "sweep"

    def __init__(self, config: SweepConfig | None = None) -> None:
        self.config = config or SweepConfig()

    @property
    def stops_early(self) -> bool:
        return False

    def search(self, session: RefinementSession, rng: np.random.Generator, log: Any) -> None:
        start = session.start
        session.evaluate_batch(
            [
                GraspRect(start.x, start.y + dy, 90.0, start.w)
                for dy in range(-self.config.reach_px, self.config.reach_px + 1)
            ]
        )


@pytest.fixture
def toys(monkeypatch):
    """The three toys, registered for the test (each registry left as it was afterwards)."""
    monkeypatch.setitem(ENGINES, "analytic", EngineEntry(f"{__name__}:AnalyticEngine", "the analytic toy bar"))
    monkeypatch.setitem(
        OBJECTIVES, "majority", ObjectiveEntry(lambda trials, _stop, _config: MajorityObjective(trials), None, "most")
    )
    monkeypatch.setitem(REFINERS, "sweep", RefinerEntry(SweepRefiner, SweepConfig, "sweeps across the bar"))
    return SimConfig(engine="analytic")


START = GraspRect(320.0, 225.0, 0.0, 50.0)
"""Along the bar and 15 px off its centre line: fails."""


def test_candidate_evaluation_runs_through_a_registered_engine_and_objective(toys):
    evaluation, engine, _ = evaluate_object("anything", sim_config=toys, objective=make_objective("majority"))
    assert isinstance(engine, AnalyticEngine) and engine.executed == 3 * len(evaluation.candidates) > 0
    assert evaluation.objective == "majority" and evaluation.object_class is ObjectClass.GRASPABLE
    assert [j.success for j in evaluation.judged] == [
        2 * sum(t.success for t in r.trials) > 3 for r in evaluation.results
    ]
    assert all("majority" in c for c in evaluation.to_dict()["candidates"])


def test_a_registered_refiner_refines_under_a_registered_objective_in_a_registered_engine(toys):
    engine = make_engine("anything", toys)
    assert not engine.evaluate(START).success
    session = RefinementSession(engine, START, make_objective("majority"), budget=300, workers=1)
    result = run_refiner(make_refiner("sweep", SweepConfig(reach_px=30)), session, seed=0)
    assert result.refiner == "sweep" and result.objective == "majority" and result.solved
    assert isinstance(result.best_result, Majority) and result.verified_success
    assert abs(result.best.theta) == 90.0 and abs(result.best.y - 240.0) <= 2  # across the bar, on its centre line
    assert result.evaluations == 62 and result.trials_used == 3 * 62 == engine.executed - 3 - 3  # start, verify
    # The built-in screen refiner runs under the registered objective too: its looks are majorities of one trial.
    looking = RefinementSession(engine, START, make_objective("majority"), budget=300, workers=1)
    screened = run_refiner(make_refiner("screen"), looking, seed=0)
    assert screened.solved and isinstance(screened.best_result, Majority) and screened.trials_used <= 300


def test_a_run_takes_the_registered_names_as_settings(toys, tmp_path):
    # A run that names no refiner and no budget gets the registered objective's own.
    assert (RunConfig(objective="majority", sim=toys).refiners, RunConfig(objective="majority").budget) == (
        ("sweep",),
        300,
    )
    config = RunConfig(objects=1, refiners=("sweep",), refine="failed", budget=60, objective="majority", sim=toys)
    assert config.refiner_config("sweep") == SweepConfig() and config.to_dict()["sweep"] == {"reach_px": 20}
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    with open_run(tmp_path) as run:
        candidates, refinements = run.store.read(CandidateRow), run.store.read(RefinementRow)
    assert candidates and all(c.robust_p is None for c in candidates)  # the toy stores nothing beside N trials
    assert [(r.refiner, r.objective) for r in refinements] == [("sweep", "majority")]
