"""Objectives: what makes a grasp successful, one module each, one registry.

``paper`` (:mod:`grasprefine.objectives.paper`): N trials, all must succeed, the paper's rule; ``robust``
(:mod:`grasprefine.objectives.robust`): robust success ``p ≥ p*`` over uncertainty samples. One setting,
``objective``, chooses for candidate evaluation, refinement (reward, budget, stop rule, what follows a search)
and verification alike.

>>> objective = make_objective("robust", RobustConfig(target_p=0.8))   # doctest: +SKIP
>>> session = RefinementSession(engine, start, objective, budget=3000)   # doctest: +SKIP

Adding an objective: write its module (a frozen class following :class:`Objective`, with a frozen settings
class if it has settings) and add one entry to :data:`OBJECTIVES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from grasprefine.objectives.base import Finish, Judged, Judgement, Objective, TrialContext
from grasprefine.objectives.paper import STOP_SCORE, TRIALS, PaperObjective, ResultCache
from grasprefine.objectives.robust import RobustCache, RobustConfig, RobustEstimate, RobustObjective, SampleCache


@dataclass(frozen=True)
class ObjectiveEntry:
    """One registered objective.

    Attributes:
        build: makes the objective from the run's trials per grasp (N), its stop score and the objective's own
            settings (an instance of ``config``; None without a ``config``).
        config: the objective's frozen settings class, the table of its name in a run's configuration (None:
            it has none beyond N and the stop score).
        description: one line for help texts.
    """

    build: Callable[[int, float, Any], Objective]
    config: type | None
    description: str


OBJECTIVES: dict[str, ObjectiveEntry] = {
    PaperObjective.name: ObjectiveEntry(
        lambda trials, stop_score, _: PaperObjective(trials, stop_score),
        None,
        "N trials, all must succeed (the paper's rule, reproducible as published)",
    ),
    RobustObjective.name: ObjectiveEntry(
        lambda _trials, _stop_score, config: RobustObjective(config),
        RobustConfig,
        "robust success p ≥ p* over uncertainty samples; reward the mean score over samples",
    ),
}
"""Objective name → how to build it, its settings class and its one-line meaning."""


def make_objective(
    name: str, config: Any | None = None, trials: int = TRIALS, stop_score: float = STOP_SCORE
) -> Objective:
    """The objective registered as ``name`` with its settings ``config`` (None: its defaults), ``trials`` per
    grasp and ``stop_score``; a ValueError naming the choices for an unknown name."""
    if name not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {name!r}")
    entry = OBJECTIVES[name]
    if entry.config is not None and config is None:
        config = entry.config()
    if entry.config is not None and not isinstance(config, entry.config):
        raise TypeError(f"objective {name!r} takes a {entry.config.__name__}, got {type(config).__name__}")
    return entry.build(trials, stop_score, config)


def budget_or_default(objective: Objective, budget: int | None) -> int:
    """``budget``, or where it is None the objective's :attr:`~Objective.default_budget`, raised to its
    :attr:`~Objective.min_budget` where its settings need more (e.g. ``[robust] max_samples`` above 500)."""
    return max(objective.default_budget, objective.min_budget) if budget is None else budget


def budget_refusal(objective: Objective, budget: int | None) -> str | None:
    """Why ``budget`` is too small for a refinement session under ``objective`` (``budget N: the robust objective
    needs at least 100 uncertainty samples …``), or None where it is not (None: the objective's default)."""
    least = objective.min_budget
    if budget is None or budget >= least:
        return None
    return (
        f"budget {budget}: the {objective.name} objective needs at least {least} {objective.budget_unit} "
        "(what one new grasp may cost)"
    )


__all__ = [
    "OBJECTIVES",
    "STOP_SCORE",
    "TRIALS",
    "Finish",
    "Judged",
    "Judgement",
    "Objective",
    "ObjectiveEntry",
    "PaperObjective",
    "ResultCache",
    "RobustCache",
    "RobustConfig",
    "RobustEstimate",
    "RobustObjective",
    "SampleCache",
    "TrialContext",
    "budget_or_default",
    "budget_refusal",
    "make_objective",
]
