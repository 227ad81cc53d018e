"""A refinement session: one object, one start grasp, one budget, the same accounting for every refiner.

Budget rule: the budget counts **simulated grasp trials** (under ``robust``, uncertainty samples): what the
objective's :meth:`~grasprefine.objectives.Objective.judge` reports it simulated for a grasp (``paper``: a new
grasp's N trials; ``robust``: its sequential estimate's samples, plus its confirmation's). A revisit answered by
the objective's cache is free (the engine does no work). Every refiner evaluates grasps only through
:meth:`RefinementSession.evaluate`, which also tracks the best grasp (by the objective's rank), the trials spent
until the first successful grasp, and whether the stop rule was met. A refiner never needs to know the
objective: a judgement reads alike (``rect``, ``success``, ``score``, ``trials``) under every objective. A
refiner may also take a cheap look at grasps (:meth:`RefinementSession.screen`, their first trials or samples):
charged alike, but never the best grasp, a success or the stop rule met. A search made of stages gives each
its share of the budget with :meth:`RefinementSession.limited`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from grasprefine.lattice import MIN_WIDTH_PX, GraspLattice, lattice_around
from grasprefine.objectives import Judgement, Objective, PaperObjective, TrialContext, budget_refusal
from grasprefine.sim.engine import Engine
from grasprefine.types import GraspRect, GraspRefineError


class BudgetExhaustedError(GraspRefineError):
    """Evaluating one more new grasp would exceed the session's trial budget."""


@dataclass
class Evaluation:
    """One grasp evaluation as the session saw it.

    Attributes:
        result: the objective's judgement of the grasp (N trials, or a robust estimate).
        cached: whether the cache answered it (nothing simulated).
        trials_used: simulated trials of the session after it.
    """

    result: Judgement
    cached: bool
    trials_used: int


@dataclass
class RefinementSession:
    """Evaluates grasps of one object for a refiner, within a budget, keeping the score.

    Attributes:
        simulator: the object's engine.
        start: the start grasp ``s_init``.
        objective: how a grasp is judged, ranked and stopped on (default: the paper's, N = 3).
        seed: seed of the trial perturbations (or uncertainty samples).
        budget: most simulated trials allowed (None: unlimited); at least the objective's ``min_budget``.
        workers: threads for the trials of one batch (None: one per core).
        cache: the objective's cache (``objective.new_cache()`` when None; share one between sessions of one
            object and objective to reuse results).
        progress: called as ``progress(stage, session)`` after each evaluation batch and each look, those the
            cache answered too (stage ``"search"``), and by :func:`~grasprefine.agents.run_refiner` before the
            objective's finish (``"finish"``; under ``robust`` the centre phase) and the verification
            (``"verification"``): what a progress bar needs. None: nothing is called.

    It keeps what the search spent as it goes: ``trials_used``, ``evaluations``, ``cache_hits``, ``best``,
    ``history`` (every evaluation) and ``look_spans`` (each :meth:`screen`: its trials before and after, and
    the grasps looked at).
    """

    simulator: Engine
    start: GraspRect
    objective: Objective = field(default_factory=PaperObjective)
    seed: int = 0
    budget: int | None = None
    workers: int | None = None
    cache: Any = None
    progress: Callable[[str, RefinementSession], None] | None = None
    trials_used: int = 0
    evaluations: int = 0
    cache_hits: int = 0
    trials_to_first_success: int | None = None
    best: Judgement | None = None
    history: list[Evaluation] = field(default_factory=list)
    look_spans: list[tuple[int, int, int]] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        refusal = budget_refusal(self.objective, self.budget)
        if refusal is not None:
            raise ValueError(refusal)
        if self.cache is None:
            self.cache = self.objective.new_cache()

    @property
    def context(self) -> TrialContext:
        """Where the session's trials run: its engine, seed and threads."""
        return TrialContext(self.simulator, self.seed, self.workers)

    @property
    def solved(self) -> bool:
        """Whether the best grasp meets the stop rule."""
        return self.best is not None and self.objective.meets_stop(self.best)

    @property
    def remaining(self) -> int | None:
        """Trials left in the budget (None: unlimited)."""
        return None if self.budget is None else self.budget - self.trials_used

    def evaluate(self, rect: GraspRect, *, confirm: bool = True) -> Evaluation:
        """Evaluate ``rect`` under the session's objective (cached); raises :class:`BudgetExhaustedError`."""
        return self.evaluate_batch([rect], confirm=confirm)[0]

    def evaluate_batch(self, rects: list[GraspRect], *, confirm: bool = True) -> list[Evaluation]:
        """Evaluate several grasps, the new ones together as the objective batches them; ``confirm``: whether
        a success found is confirmed on fresh trials where the objective confirms (:class:`TrialContext`).

        Grasps are charged in order; if the budget runs out part-way, those that fit are evaluated and
        recorded, then :class:`BudgetExhaustedError` is raised.
        """
        context = dataclasses.replace(self.context, confirm=confirm)
        judged = self.objective.judge(context, rects, self.cache, self.remaining)
        evaluations = []
        for one in judged:
            self.trials_used += one.simulated
            evaluations.append(self._record(one.judgement, cached=one.simulated == 0))
        self.report("search")
        if len(judged) < len(rects):
            raise BudgetExhaustedError(f"budget of {self.budget} trials spent")
        return evaluations

    def screen(self, rects: list[GraspRect], samples: int = 1) -> list[Judgement]:
        """A cheap look at each grasp: its judgement on its first ``samples`` trials (uncertainty samples), charged
        to the budget like an evaluation (cached looks free) but not an evaluation: it is never the best grasp,
        a success or the stop rule met (:meth:`~grasprefine.objectives.Objective.screen`). Raises
        :class:`BudgetExhaustedError` as :meth:`evaluate_batch` does, after charging the looks that fit."""
        looks = self.objective.screen(self.context, rects, samples, self.cache, self.remaining)
        before = self.trials_used
        self.trials_used += sum(look.simulated for look in looks)
        self.look_spans.append((before, self.trials_used, len(looks)))
        self.report("search")
        if len(looks) < len(rects):
            raise BudgetExhaustedError(f"budget of {self.budget} trials spent")
        return [look.judgement for look in looks]

    @contextlib.contextmanager
    def limited(self, trials: int | None) -> Iterator[None]:
        """Within the block, the session's budget is at most ``trials`` (simulated trials; under ``robust``,
        uncertainty samples) counted from the session's start, the start grasp's evaluation included, not the
        block's own spend (None: the session's own budget): one stage of a search that hands the rest of the
        budget to another. A :class:`BudgetExhaustedError` at that limit ends the block, not the search; the
        session's own budget holds again after the block, however it ends.

        Raises:
            ValueError: ``trials`` negative.
        """
        if trials is not None and trials < 0:
            raise ValueError(f"a session's limit is a count of trials, got {trials}")
        budget = self.budget
        if trials is not None:
            self.budget = trials if budget is None else min(budget, trials)
        try:
            yield
        except BudgetExhaustedError:
            if self.budget == budget:  # the session's own budget is spent: the search ends
                raise
        finally:
            self.budget = budget

    def report(self, stage: str) -> None:
        """Tell :attr:`progress`, if set, that the session is at ``stage``."""
        if self.progress is not None:
            self.progress(stage, self)

    def meets_stop(self, result: Judgement) -> bool:
        """Whether a search may end at ``result`` (the objective's stop rule)."""
        return self.objective.meets_stop(result)

    def rank(self, result: Judgement) -> tuple[Any, ...]:
        """The objective's sort key of ``result`` (larger is better)."""
        return self.objective.rank(result)

    def _record(self, result: Judgement, cached: bool) -> Evaluation:
        self.evaluations += 1
        self.cache_hits += int(cached)
        if result.success and self.trials_to_first_success is None:
            self.trials_to_first_success = self.trials_used
        if self.best is None or self.objective.rank(result) > self.objective.rank(self.best):
            self.best = result
        evaluation = Evaluation(result, cached, self.trials_used)
        self.history.append(evaluation)
        return evaluation

    def lattice(self, min_width_px: float = MIN_WIDTH_PX) -> GraspLattice:
        """The action lattice around ``start`` (:func:`grasprefine.lattice.lattice_around`)."""
        return lattice_around(self.simulator, self.start, min_width_px)

    @property
    def wall_s(self) -> float:
        """Seconds since the session started."""
        return time.perf_counter() - self.started
