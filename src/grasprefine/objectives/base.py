"""What an objective is: how it judges grasps (and looks at them cheaply), ranks them, stops a search, finishes it,
verifies and stores.

An objective is a frozen object behind :data:`grasprefine.objectives.OBJECTIVES`. A refinement session
(:class:`~grasprefine.refinement.RefinementSession`) charges its budget and records what the objective returns;
candidate evaluation (:func:`~grasprefine.evaluation.evaluate_object`) classifies an object by it; nothing else
asks which objective is in force. Adding one means one module with a class following :class:`Objective` and one
entry in the registry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from grasprefine.lattice import GraspLattice
from grasprefine.sim.engine import Engine
from grasprefine.types import GraspRect, GraspResult, TrialResult, WorldGrasp


class Judgement(Protocol):
    """One grasp as an objective judged it: N trials (:class:`~grasprefine.types.GraspResult`) or a robust
    estimate (:class:`~grasprefine.objectives.robust.RobustEstimate`); every judgement ranks alike."""

    rect: GraspRect
    world: WorldGrasp
    trials: tuple[TrialResult, ...]

    @property
    def success(self) -> bool:
        """Whether the grasp succeeds under the objective."""
        ...

    @property
    def score(self) -> float:
        """Its mean trial score (paper eq. 1, in [-1, 1]): the refinement reward."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        ...


@dataclass(frozen=True)
class Judged:
    """A judgement and what it cost.

    Attributes:
        judgement: the grasp's judgement.
        simulated: trials (or uncertainty samples) simulated for it; 0 when a cache answered (free).
    """

    judgement: Judgement
    simulated: int


@dataclass(frozen=True)
class TrialContext:
    """Where an objective's trials run.

    Attributes:
        engine: the object's engine.
        seed: the seed of the trial perturbations (or uncertainty samples).
        workers: threads for a batch of trials (None: one per core).
        confirm: whether a success :meth:`Objective.judge` finds is confirmed on fresh trials, where the
            objective confirms (``robust``: with :attr:`~grasprefine.objectives.robust.RobustConfig.confirm`);
            False only in ``judge``, where a refiner that compares a few grasps, not hundreds, asked for none
            (:meth:`~grasprefine.refinement.RefinementSession.evaluate_batch`; ``docs/refinement.md``,
            "Confirmation"). An objective that confirms nothing ignores it; ``min_budget`` must still cover a
            confirmed evaluation (the start's is one), and a revisit returns what was stored either way.
    """

    engine: Engine
    seed: int = 0
    workers: int | None = None
    confirm: bool = True


@dataclass(frozen=True)
class Finish:
    """What an objective did after a search that met its stop rule (e.g. the robust centre phase).

    Attributes:
        best: the grasp the refinement returns.
        trials_used: trials (or samples) simulated, outside the search's budget.
        moves: moves from the search's best grasp to ``best``.
    """

    best: Judgement
    trials_used: int = 0
    moves: int = 0


class Objective(Protocol):
    """How grasps are judged, ranked, stopped on, finished, verified and stored.

    Attributes:
        name: the registry name (``paper``, ``robust``).
        meaning: what success means, for reports (a phrase).
        first_success: what a search's first success is, for reports (a phrase).
        candidate_judging: what :meth:`judge_candidates` judges the labeller's candidates by, for reports (a
            phrase, e.g. ``their robust estimates``); None where it returns no judgements (the N-trial results
            are the judgements).
        check_first_sample: where ``grasprefine robustness`` numbers its uncertainty samples from on a run made
            under this objective: the first one no search or verification of it draws.
        default_budget: the budget (in ``budget_unit``) of a refinement that sets none (``grasprefine run``,
            ``refine``): what the objective's searches are designed for (:func:`budget_or_default` raises it to
            :attr:`min_budget` where the settings need more).
        budget_unit: what a budget counts, for reports (``trials``, ``uncertainty samples``).
        default_refiners: registry names of the refiners a run or ``refine`` uses when none is named: the ones
            designed for ``default_budget`` of this objective.
    """

    name: ClassVar[str]
    meaning: ClassVar[str]
    first_success: ClassVar[str]
    candidate_judging: ClassVar[str | None]
    check_first_sample: ClassVar[int]
    default_budget: ClassVar[int]
    budget_unit: ClassVar[str]
    default_refiners: ClassVar[tuple[str, ...]]

    @property
    def min_budget(self) -> int:
        """The smallest trial budget a refinement session needs (what one new grasp may cost)."""
        ...

    def new_cache(self) -> Any:
        """A fresh in-memory cache of this objective's results, shared by the sessions it is given to."""
        ...

    def judge(
        self, context: TrialContext, rects: Sequence[GraspRect], cache: Any, budget_left: int | None
    ) -> list[Judged]:
        """The judgements of ``rects``, in order, as many as ``budget_left`` trials pay for (a prefix; None:
        unlimited); what ``cache`` answers is free."""
        ...

    def screen(
        self, context: TrialContext, rects: Sequence[GraspRect], samples: int, cache: Any, budget_left: int | None
    ) -> list[Judged]:
        """A cheap look at each of ``rects``, in order: its judgement on its first ``samples`` trials (or
        uncertainty samples) alone, as many as ``budget_left`` pays for (a prefix; None: unlimited); what
        ``cache`` answers is free. A look ranks grasps for a search; it is never a success a search may stop on."""
        ...

    def judge_candidates(self, context: TrialContext, results: Sequence[GraspResult]) -> tuple[Judgement, ...]:
        """The judgements of the labeller's candidates, given their N-trial ``results``; empty when the
        objective judges by those results themselves. Each candidate's judgement must depend on that candidate
        alone (not on its place in ``results`` or on the others): a run judges them one at a time, only as many
        as it needs (:class:`~grasprefine.evaluation.Judging`), and counts on getting the judgements that
        judging all of them at once gives."""
        ...

    def rank(self, judgement: Judgement) -> tuple[Any, ...]:
        """The sort key of grasps: larger is better (a successful grasp before any that is not)."""
        ...

    def meets_stop(self, judgement: Judgement) -> bool:
        """The stop rule: whether a search may end at this grasp."""
        ...

    def finish(self, context: TrialContext, lattice: GraspLattice, best: Judgement, cache: Any) -> Finish:
        """After a search that met the stop rule: the grasp to return (``best`` itself, or better)."""
        ...

    def verify(self, context: TrialContext, rect: GraspRect, cache: Any) -> Judgement:
        """The judgement of ``rect`` on fresh trials (never drawn by a search)."""
        ...

    def candidate_columns(self, judgement: Judgement | None) -> dict[str, Any]:
        """What a run stores of a candidate's judgement beside its N trials (columns of ``candidates``)."""
        ...

    def verification_columns(self, judgement: Judgement) -> dict[str, Any]:
        """What a run stores of a verification beside its trials (columns of ``refinements``)."""
        ...

    def describe(self, judgement: Judgement) -> str:
        """A judgement in a few words, for text output (e.g. its trials' outcomes, or successes of samples)."""
        ...

    @property
    def stop_rule(self) -> str:
        """Where the stop rule ends a search, for reports (a phrase: "a grasp …")."""
        ...
