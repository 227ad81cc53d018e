"""The paper's objective: N seeded trials per grasp, all must succeed; the reward is their mean score.

A grasp's judgement is its :class:`~grasprefine.types.GraspResult` (trials ``0 … N-1`` of the seeded series);
the stop rule is success in all trials with a mean score of at least ``stop_score`` (the paper's "r = 1", which
a continuous score never reaches exactly: 0.95 is a mean rotation of at most 9°, inside ``lifted_stable``);
verification is trials ``N … 2N-1``. Grasp results are memoised by :class:`ResultCache`: a key is (object,
rectangle, trials, seed, first trial, simulator-settings digest), the disk cache one SQLite file shared by any
number of objects and runs, a cached answer the complete grasp result.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

from grasprefine.keyed_cache import KeyedCache
from grasprefine.lattice import GraspLattice
from grasprefine.objectives.base import Finish, Judged, Judgement, TrialContext
from grasprefine.sim.engine import Engine
from grasprefine.sim.trial import TRIALS
from grasprefine.types import GraspRect, GraspResult, Outcome, TrialResult, WorldGrasp

STOP_SCORE = 0.95
"""The paper objective's stop rule: a grasp succeeding in all trials with at least this mean score."""


def cache_key(obj: str, rect: GraspRect, trials: int, seed: int, first_trial: int, digest: str) -> str:
    """The cache key of one grasp evaluation (the rectangle at full float precision)."""
    return json.dumps([obj, [repr(v) for v in rect.as_tuple()], trials, seed, first_trial, digest])


def result_to_record(result: GraspResult) -> str:
    """A complete JSON record of a grasp result."""
    return json.dumps(asdict(result))


def result_from_record(record: str) -> GraspResult:
    """The grasp result of :func:`result_to_record`, equal to the original."""
    data = json.loads(record)
    trials = tuple(
        TrialResult(**{**t, "outcome": Outcome(t["outcome"]), "perturbation": t["perturbation"]})
        for t in data["trials"]
    )
    world = data["world"]
    world = WorldGrasp(**{**world, "position": tuple(world["position"])})
    return GraspResult(GraspRect(**data["rect"]), world, trials)


class ResultCache(KeyedCache[GraspResult]):
    """Grasp results by key (:func:`cache_key`), in memory, backed by an SQLite file when ``path`` is given.

    Counts ``hits`` and ``misses`` of :meth:`get`.
    """

    table = "grasp_results"
    encode = staticmethod(result_to_record)
    decode = staticmethod(result_from_record)


def cached_results(
    engine: Engine,
    rects: Sequence[GraspRect],
    trials: int,
    seed: int,
    cache: ResultCache | None,
    workers: int | None = None,
    affordable: int | None = None,
) -> list[tuple[GraspResult, bool] | None]:
    """The N-trial results of ``rects`` (trials ``0 … trials-1``), from ``cache`` where it has them (new ones are
    put there), simulating at most ``affordable`` new grasps (None: all; the first new ones in order) together.

    Returns:
        Per rectangle its result and whether it was simulated for this rectangle (a repeat within ``rects`` is
        simulated once), or None where it was new and not affordable.
    """
    keys = [cache_key(engine.name, rect, trials, seed, 0, engine.config.digest) for rect in rects]
    found = [None if cache is None else cache.get(key) for key in keys]
    new = {key: rect for key, rect, result in zip(keys, rects, found, strict=True) if result is None}
    chosen = list(new) if affordable is None else list(new)[: max(0, affordable)]
    simulated = engine.evaluate_many([new[key] for key in chosen], trials, seed, workers, force=True)
    fresh = dict(zip(chosen, simulated, strict=True))
    for key, result in fresh.items():
        if cache is not None:
            cache.put(key, result)
    answers: list[tuple[GraspResult, bool] | None] = []
    charged: set[str] = set()
    for key, result in zip(keys, found, strict=True):
        if result is not None:
            answers.append((result, False))
        elif key in fresh:
            answers.append((fresh[key], key not in charged))
            charged.add(key)
        else:
            answers.append(None)
    return answers


@dataclass(frozen=True)
class PaperObjective:
    """The paper's rule (see the module docstring).

    Attributes:
        trials: N, seeded trials per grasp (and per verification).
        stop_score: a grasp succeeding in all trials with at least this mean score ends a search.
    """

    name: ClassVar[str] = "paper"
    meaning: ClassVar[str] = "success in all N trials (the paper's test)"
    first_success: ClassVar[str] = "a grasp succeeding in all N trials"
    candidate_judging: ClassVar[str | None] = None  # the N trials themselves
    check_first_sample: ClassVar[int] = 0  # it draws no uncertainty samples
    default_budget: ClassVar[int] = 9000
    """The paper's full DQN budget: 25 episodes × 120 steps × 3 trials."""
    budget_unit: ClassVar[str] = "trials"
    default_refiners: ClassVar[tuple[str, ...]] = ("dqn",)
    """The paper's per-object DQN."""
    trials: int = TRIALS
    stop_score: float = STOP_SCORE

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"trials must be at least 1, got {self.trials}")

    @property
    def min_budget(self) -> int:
        """One grasp's N trials."""
        return self.trials

    def new_cache(self) -> ResultCache:
        """An in-memory :class:`ResultCache`."""
        return ResultCache()

    def judge(
        self, context: TrialContext, rects: Sequence[GraspRect], cache: ResultCache, budget_left: int | None
    ) -> list[Judged]:
        """N trials of each new grasp, simulated together (their trials share the threads), as many as the
        budget pays for; cached grasps and repeats within ``rects`` are free."""
        return _charged(context, rects, self.trials, cache, budget_left)

    def screen(
        self,
        context: TrialContext,
        rects: Sequence[GraspRect],
        samples: int,
        cache: ResultCache,
        budget_left: int | None,
    ) -> list[Judged]:
        """The first ``samples`` of each grasp's seeded trials (cached apart from its N-trial results)."""
        return _charged(context, rects, samples, cache, budget_left)

    def judge_candidates(self, context: TrialContext, results: Sequence[GraspResult]) -> tuple[Judgement, ...]:
        """None beyond the N-trial results themselves."""
        return ()

    def rank(self, judgement: Judgement) -> tuple[bool, float]:
        """(success in all trials, mean score), as published."""
        return (judgement.success, judgement.score)

    def meets_stop(self, judgement: Judgement) -> bool:
        """Success in all trials with a mean score of at least ``stop_score``."""
        return judgement.success and judgement.score >= self.stop_score

    def finish(self, context: TrialContext, lattice: GraspLattice, best: Judgement, cache: ResultCache) -> Finish:
        """The search's best grasp, as it is."""
        return Finish(best)

    def verify(self, context: TrialContext, rect: GraspRect, cache: ResultCache) -> GraspResult:
        """Trials ``N … 2N-1`` of ``rect``: perturbations no search used."""
        return context.engine.evaluate(rect, self.trials, context.seed, force=True, first_trial=self.trials)

    def candidate_columns(self, judgement: Judgement | None) -> dict[str, Any]:
        """Nothing beside the N trials."""
        return {}

    def verification_columns(self, judgement: Judgement) -> dict[str, Any]:
        """Nothing beside the verification trials."""
        return {}

    def describe(self, judgement: Judgement) -> str:
        """Its trials' outcomes."""
        return ", ".join(str(t.outcome) for t in judgement.trials)

    @property
    def stop_rule(self) -> str:
        """The stop rule in words."""
        return f"a grasp succeeding in all trials with a mean score of at least {self.stop_score}"


def _charged(
    context: TrialContext, rects: Sequence[GraspRect], trials: int, cache: ResultCache, budget_left: int | None
) -> list[Judged]:
    """The ``trials``-trial results of ``rects`` as judgements, in order, as many as ``budget_left`` pays for (a
    prefix; None: unlimited), each charged ``trials`` when simulated and nothing when cached."""
    affordable = None if budget_left is None else budget_left // trials
    answers = cached_results(context.engine, rects, trials, context.seed, cache, context.workers, affordable)
    judged = []
    for answer in answers:
        if answer is None:
            break
        result, simulated = answer
        judged.append(Judged(result, trials if simulated else 0))
    return judged
