"""A refinement session: one object, one start grasp, one budget, the same accounting for every refiner.

Budget rule: the budget counts **simulated grasp trials**. Under the ``paper`` objective a state evaluated for
the first time costs its ``N`` trials; under ``robust`` it costs the uncertainty samples its sequential estimate
simulated (10–50; samples already in the session's sample cache are free) plus, when it is a robust success,
those of its confirmation on fresh samples (``RobustConfig.confirm``), and a new grasp is evaluated only while
the budget holds ``RobustConfig.max_evaluation_samples`` more. A revisit answered by the cache is free (the
simulator does no work). Every refiner evaluates grasps only through :meth:`RefinementSession.evaluate`, which
also tracks the best grasp, the trials spent until the first successful grasp, and whether the stop criterion
was met. A refiner never needs to know the objective: an evaluation's result reads alike (``rect``,
``success``, ``score``, ``trials``) under both.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from grasprefine.geometry import metres_to_pixels
from grasprefine.refinement.cache import ResultCache, cache_key
from grasprefine.refinement.lattice import GraspLattice
from grasprefine.refinement.objective import Objective
from grasprefine.robust import (
    Decision,
    RobustConfig,
    RobustEstimate,
    SampleCache,
    confirmation_first_sample,
    estimate_robust,
)
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect, GraspRefineError, GraspResult

Result = GraspResult | RobustEstimate
"""What an evaluation returns: N trials (``paper``) or a robust estimate (``robust``); both rank alike."""


class BudgetExhaustedError(GraspRefineError):
    """Evaluating one more new grasp would exceed the session's trial budget."""


@dataclass
class Evaluation:
    """One grasp evaluation as the session saw it.

    Attributes:
        result: the grasp result (N trials) or, under ``robust``, its robust estimate.
        cached: whether the cache answered it.
        trials_used: simulated trials of the session after it.
    """

    result: Result
    cached: bool
    trials_used: int


@dataclass
class RefinementSession:
    """Evaluates grasps of one object for a refiner, within a budget, keeping the score.

    Attributes:
        simulator: the object's simulator.
        start: the start grasp ``s_init``.
        trials: trials per grasp (N).
        seed: seed of the trial perturbations.
        budget: most simulated trials allowed (None: unlimited).
        stop_score: under ``paper``, a grasp that succeeds in all trials with a mean score at least this solves
            the session (under ``robust`` a confident robust success does, see :func:`meets_stop`).
        cache: the result cache (shared between sessions of one object to reuse results).
        workers: threads for the N trials of one grasp, or the samples of one batch (None: one per core).
        objective: how a grasp is judged (:class:`Objective`).
        robust: the robust estimator's settings (``robust`` objective).
        samples: the uncertainty-sample cache of the robust estimates (cached samples are free).
        confirmations: confirmation estimates made so far (``robust`` with ``confirm``; :meth:`confirmation`).
    """

    simulator: GraspSimulator
    start: GraspRect
    trials: int = 3
    seed: int = 0
    budget: int | None = None
    stop_score: float = 0.95
    cache: ResultCache = field(default_factory=ResultCache)
    workers: int | None = None
    objective: Objective = Objective.PAPER
    robust: RobustConfig = field(default_factory=RobustConfig)
    samples: SampleCache = field(default_factory=SampleCache)
    trials_used: int = 0
    evaluations: int = 0
    cache_hits: int = 0
    trials_to_first_success: int | None = None
    best: Result | None = None
    confirmations: int = 0
    _estimates: dict[str, RobustEstimate] = field(default_factory=dict, repr=False)
    history: list[Evaluation] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        least = self.robust.max_evaluation_samples
        if self.objective is Objective.ROBUST and self.budget is not None and self.budget < least:
            raise ValueError(f"a robust session needs a budget of at least {least} (max_samples, twice with confirm)")

    @property
    def solved(self) -> bool:
        """Whether the best grasp meets the stop criterion."""
        return self.best is not None and meets_stop(self.best, self.stop_score)

    @property
    def remaining(self) -> int | None:
        """Trials left in the budget (None: unlimited)."""
        return None if self.budget is None else self.budget - self.trials_used

    def evaluate(self, rect: GraspRect) -> Evaluation:
        """Evaluate ``rect`` under the session's objective (cached); raises :class:`BudgetExhaustedError`."""
        return self.evaluate_batch([rect])[0]

    def evaluate_batch(self, rects: list[GraspRect]) -> list[Evaluation]:
        """Evaluate several grasps, simulating the new ones together (``paper``: their trials share the threads;
        ``robust``: one sequential estimate after another, each batch of samples on the threads).

        Grasps are charged in order; if the budget runs out part-way, those that fit are evaluated and
        recorded, then :class:`BudgetExhaustedError` is raised.
        """
        if self.objective is Objective.ROBUST:
            return [self._evaluate_robust(rect) for rect in rects]
        sim = self.simulator
        digest = sim.config.digest
        keys = [cache_key(sim.name, rect, self.trials, self.seed, 0, digest) for rect in rects]
        found = [self.cache.get(key) for key in keys]
        new: dict[str, GraspRect] = {}
        for key, rect, result in zip(keys, rects, found, strict=True):
            if result is None and key not in new:
                new[key] = rect
        affordable = list(new)
        if self.budget is not None:
            affordable = affordable[: max(0, (self.budget - self.trials_used) // self.trials)]
        if affordable:
            results = sim.evaluate_many([new[k] for k in affordable], self.trials, self.seed, self.workers, force=True)
            for key, result in zip(affordable, results, strict=True):
                self.cache.put(key, result)
        charged, evaluations = set(), []
        for key, result in zip(keys, found, strict=True):
            if result is not None:
                evaluations.append(self._record(result, cached=True))
            elif key in charged:  # a repeat within the batch: answered by the cache
                evaluations.append(self._record(self.cache.peek(key), cached=True))
            elif key in new and key in affordable:
                charged.add(key)
                self.trials_used += self.trials
                evaluations.append(self._record(self.cache.peek(key), cached=False))
            else:
                raise BudgetExhaustedError(f"budget of {self.budget} trials spent")
        return evaluations

    def _evaluate_robust(self, rect: GraspRect) -> Evaluation:
        key = cache_key(self.simulator.name, rect, self.robust.max_samples, self.seed, 0, self.simulator.config.digest)
        known = self._estimates.get(key)
        if known is not None:
            return self._record(known, cached=True)
        if self.budget is not None and self.budget - self.trials_used < self.robust.max_evaluation_samples:
            raise BudgetExhaustedError(f"budget of {self.budget} trials spent")
        estimate = estimate_robust(
            self.simulator, rect, self.robust, self.seed, cache=self.samples, workers=self.workers
        )
        simulated = estimate.simulated
        if estimate.success and self.robust.confirm:
            estimate = self.confirmation(rect)
            simulated += estimate.simulated
        self._estimates[key] = estimate
        self.trials_used += simulated
        return self._record(estimate, cached=simulated == 0)

    def confirmation(self, rect: GraspRect) -> RobustEstimate:
        """The sequential estimate of ``rect`` on its confirmation block (fresh samples, the same whoever asks),
        through the session's sample cache; counted in :attr:`confirmations`, not charged to the budget nor
        recorded (the caller accounts for ``simulated``)."""
        self.confirmations += 1
        first = confirmation_first_sample(rect, self.robust.max_samples)
        return estimate_robust(
            self.simulator, rect, self.robust, self.seed, first, cache=self.samples, workers=self.workers
        )

    def fixed_estimate(self, rect: GraspRect, samples: int) -> RobustEstimate:
        """The robust estimate of ``rect`` over exactly the first ``samples`` samples (all drawn, comparable
        between grasps), through the session's sample cache; not charged to the budget nor recorded (the
        caller accounts for ``simulated``)."""
        config = dataclasses.replace(
            self.robust, max_samples=samples, min_samples=min(samples, self.robust.min_samples)
        )
        return estimate_robust(
            self.simulator, rect, config, self.seed, sequential=False, cache=self.samples, workers=self.workers
        )

    def _record(self, result: Result, cached: bool) -> Evaluation:
        self.evaluations += 1
        self.cache_hits += int(cached)
        if result.success and self.trials_to_first_success is None:
            self.trials_to_first_success = self.trials_used
        if self.best is None or rank(result) > rank(self.best):
            self.best = result
        evaluation = Evaluation(result, cached, self.trials_used)
        self.history.append(evaluation)
        return evaluation

    def lattice(self, min_width_px: float = 4.0) -> GraspLattice:
        """The action lattice around ``start``: centres in the image, openings from ``min_width_px`` to the
        gripper's maximum in pixels at the depth of the object's top."""
        sim = self.simulator
        mask, depth = sim.image.mask, sim.image.depth
        top_depth = float(depth[mask].min()) if mask.any() else sim.camera.position[2]
        max_width = metres_to_pixels(sim.camera, sim.config.gripper.max_opening, top_depth)
        return GraspLattice(self.start, (sim.camera.width, sim.camera.height), min_width_px, max_width)

    @property
    def wall_s(self) -> float:
        """Seconds since the session started."""
        return time.perf_counter() - self.started


def rank(result: Result) -> tuple[bool, bool, float]:
    """Ordering of grasps: a successful one (all N trials, or robust success) beats any that is not; then, under
    ``robust``, a confident one (an ``accept`` decision) beats one that is not; then the mean score (over the
    trials, or over the uncertainty samples). Under ``paper`` the middle key is always False, so the order is
    (success, score) as published."""
    return (result.success, _confident(result), result.score)


def meets_stop(result: Result, stop_score: float) -> bool:
    """The stop rule. ``paper``: success in all trials with a mean score of at least ``stop_score``.
    ``robust`` (a :class:`RobustEstimate`): a *confident* robust success, the ``accept`` decision (the Wilson
    lower bound reaches ``p*``: with the defaults, no failure in at least 35 samples). Stopping on
    the point estimate alone ends searches on grasps whose true ``p`` is just below ``p*`` as often as just above
    it: in a 300-object run 5 of 11 DQN searches stopped on grasps holding 72–88 % of 50 fresh samples. A
    search that never reaches it spends its budget and returns its best grasp, as under ``paper``.
    ``stop_score`` does not apply under ``robust``."""
    if isinstance(result, RobustEstimate):
        return _confident(result)
    return result.success and result.score >= stop_score


def _confident(result: Result) -> bool:
    return isinstance(result, RobustEstimate) and result.decision is Decision.ACCEPT
