"""What every refiner shares: the result it returns, and running it on a session with verification."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from grasprefine.objectives import Judgement, RobustEstimate
from grasprefine.refinement import BudgetExhaustedError, RefinementSession
from grasprefine.types import GraspRect, SearchCounts


@dataclass
class EpisodeLog:
    """Per-episode series that an episodic refiner appends to, once per finished episode.

    A series that a refiner does not produce stays empty; an episode cut short by the budget is not recorded.

    Attributes:
        rewards: mean reward (score, paper eq. 1) of each episode's steps.
        td_losses: mean TD loss (MSE, reward units squared) of each episode's learning steps; None for an
            episode without a learning step (the replay buffer still filling).
        epsilons: exploration rate ε at each episode's first step.
        ends: the search's simulated trials when each recorded episode ended (cumulative; empty without a
            session).
        session: the session the episodes run in, whose trial count dates each episode's end (None: an
            environment without one).
    """

    session: RefinementSession | None = None
    rewards: list[float] = field(default_factory=list)
    td_losses: list[float | None] = field(default_factory=list)
    epsilons: list[float] = field(default_factory=list)
    ends: list[int] = field(default_factory=list)

    def end_episode(self, mean_reward: float) -> None:
        """Record a finished episode's mean reward and when (in simulated trials) it ended."""
        self.rewards.append(mean_reward)
        if self.session is not None:
            self.ends.append(self.session.trials_used)


@dataclass(frozen=True)
class RefinementResult(SearchCounts):
    """The outcome of refining one start grasp: what its search spent (:class:`~grasprefine.types.SearchCounts`)
    and the following.

    Attributes:
        refiner: the refiner's registry name.
        object: the object specification.
        start: the start grasp ``s_init`` and its evaluation.
        start_result: the start grasp's N-trial result (``robust``: its robust estimate).
        best: the best grasp found (by the objective's rank: a successful one before any that is not, under
            ``robust`` then a confident one, then mean score), after what the objective does once a search met
            its stop rule (``robust``: the centre phase, after a refiner that ``finishes``).
        best_result: its N-trial result during the search (``robust``: its estimate; its confirmation when it
            was confirmed, over the centre phase's fixed samples when that phase moved it without ``confirm``).
        solved: whether the search's best grasp met the stop criterion.
        episode_rewards: average reward of each episode (episodic refiners; empty otherwise).
        episode_td_losses: mean TD loss of each episode (learning refiners; None: no learning step).
        episode_epsilons: ε at the start of each episode (ε-greedy refiners; empty otherwise).
        history: every evaluation in order: ``(x, y, θ, w)``, mean score, success.
        history_trials: the search's simulated trials after each evaluation of ``history`` (cumulative; a
            cache hit adds none).
        episode_ends: the search's simulated trials when each episode of ``episode_rewards`` ended.
        look_spans: each cheap look of the search (:meth:`~grasprefine.refinement.RefinementSession.screen`):
            its simulated trials before and after, and the grasps looked at.
        verification: the best grasp re-run with N fresh trials (perturbations never used in the search);
            under ``robust`` its estimate over ``verify_samples`` fresh uncertainty samples.
        objective: the name of the search's objective (``paper`` or ``robust``).
        centre_trials_used: trials simulated after the search by the objective's finish (``robust``: the
            centre phase's samples; outside ``trials_used``).
        centre_moves: moves the finish took and kept (``robust``: 0 when the grasp the centre phase climbed to
            failed its confirmation and the search's grasp was kept).
        verification_record: what the objective stores of the verification beside its trials (the
            ``verify_*`` columns; empty under ``paper``).
    """

    refiner: str
    object: str
    start: GraspRect
    start_result: Judgement
    best: GraspRect
    best_result: Judgement
    solved: bool
    episode_rewards: tuple[float, ...]
    episode_td_losses: tuple[float | None, ...]
    episode_epsilons: tuple[float, ...]
    history: tuple[tuple[tuple[float, float, float, float], float, bool], ...]
    verification: Judgement | None = None
    objective: str = "paper"
    centre_trials_used: int = 0
    centre_moves: int = 0
    verification_record: dict[str, Any] = field(default_factory=dict)
    history_trials: tuple[int, ...] = ()
    episode_ends: tuple[int, ...] = ()
    look_spans: tuple[tuple[int, int, int], ...] = ()

    @property
    def verified_success(self) -> bool:
        """True when the best grasp succeeded in all fresh verification trials (``robust``: its fresh estimate
        reaches ``p*``)."""
        return self.verification is not None and self.verification.success

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (history as plain lists)."""
        return {
            "refiner": self.refiner,
            "object": self.object,
            "start": list(self.start.as_tuple()),
            "start_score": self.start_result.score,
            "start_success": self.start_result.success,
            "best": list(self.best.as_tuple()),
            "best_score": self.best_result.score,
            "best_success": self.best_result.success,
            "solved": self.solved,
            "verified_success": self.verified_success,
            "verified_score": None if self.verification is None else self.verification.score,
            "verification_outcomes": []
            if self.verification is None
            else [str(t.outcome) for t in self.verification.trials],
            "trials_used": self.trials_used,
            "trials_to_first_success": self.trials_to_first_success,
            "evaluations": self.evaluations,
            "cache_hits": self.cache_hits,
            "wall_s": self.wall_s,
            "episode_rewards": list(self.episode_rewards),
            "episode_td_losses": list(self.episode_td_losses),
            "episode_epsilons": list(self.episode_epsilons),
            "objective": self.objective,
            "centre_trials_used": self.centre_trials_used,
            "centre_moves": self.centre_moves,
            "robust_verification": self.verification.to_dict()
            if isinstance(self.verification, RobustEstimate)
            else None,
            "history": [
                {"rect": list(rect), "score": score, "success": success} for rect, score, success in self.history
            ],
            "history_trials": list(self.history_trials),
            "episode_ends": list(self.episode_ends),
            "look_spans": [list(span) for span in self.look_spans],
        }


class Refiner(Protocol):
    """A search for a better grasp, evaluating grasps only through the session it is given.

    A refiner may also have ``finishes`` (a bool; True where it has none): whether the objective's finish
    (``robust``: the centre phase) follows a search that met the stop rule (:func:`run_refiner`).
    """

    name: ClassVar[str]

    @property
    def stops_early(self) -> bool:
        """Whether the search ends at the first grasp meeting the session's stop rule."""
        ...

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Search until the budget is spent, the session is solved (if the refiner stops early) or the
        refiner's own schedule ends, appending each finished episode's series to ``log`` (episodic refiners
        only). :class:`BudgetExhaustedError` may escape: the caller treats it as the end of the search."""
        ...


def require_counts(config: Any, *names: str) -> None:
    """Raise a ValueError naming the first of ``config``'s fields ``names`` that is below 1 (a count)."""
    for name in names:
        if getattr(config, name) < 1:
            raise ValueError(f"{name} must be at least 1, got {getattr(config, name)}")


def require_fractions(config: Any, *names: str) -> None:
    """Raise a ValueError naming the first of ``config``'s fields ``names`` outside (0, 1] (a share or a weight)."""
    for name in names:
        if not 0 < getattr(config, name) <= 1:
            raise ValueError(f"{name} must be in (0, 1], got {getattr(config, name)}")


def require_positive(config: Any, *names: str) -> None:
    """Raise a ValueError naming the first of ``config``'s fields ``names`` (tuples of lengths or scales) with a
    value that is not above 0."""
    for name in names:
        if not all(math.isfinite(value) and value > 0 for value in getattr(config, name)):
            raise ValueError(f"{name} must be finite and above 0 in every coordinate, got {getattr(config, name)}")


def run_refiner(refiner: Refiner, session: RefinementSession, seed: int = 0, verify: bool = True) -> RefinementResult:
    """Evaluate the start grasp, run ``refiner``'s search, let the objective finish it, verify the best grasp.

    The start's evaluation is charged to the budget like any other grasp, for every refiner alike.
    ``seed`` seeds the refiner's own randomness (exploration, sampling), not the trial perturbations. Once the
    search has met the stop rule, the objective's :meth:`~grasprefine.objectives.Objective.finish` may move the
    best grasp (``robust``: the centre phase, with its own ``centre_budget``), unless the refiner's optional
    ``finishes`` is False (the learned refiner's by default); the verification is the objective's (``paper``:
    N fresh trials; ``robust``: ``verify_samples`` fresh samples).
    """
    start = session.evaluate(session.start).result
    rng = np.random.default_rng(seed)
    log = EpisodeLog(session)
    if not (refiner.stops_early and session.solved):  # a start that already meets the rule needs no search
        with contextlib.suppress(BudgetExhaustedError):  # the budget ends the search like any other stop
            refiner.search(session, rng, log)
    objective, context = session.objective, session.context
    solved = session.solved
    finishes = solved and getattr(refiner, "finishes", True)  # an optional member of the protocol
    if finishes:
        session.report("finish")
    finish = objective.finish(context, session.lattice(), session.best, session.cache) if finishes else None
    best = session.best if finish is None else finish.best
    if verify:
        session.report("verification")
    verification = objective.verify(context, best.rect, session.cache) if verify else None
    return RefinementResult(
        refiner=refiner.name,
        object=session.simulator.name,
        start=session.start,
        start_result=start,
        best=best.rect,
        best_result=best,
        solved=solved,
        **SearchCounts.values_of(session),
        episode_rewards=tuple(log.rewards),
        episode_td_losses=tuple(log.td_losses),
        episode_epsilons=tuple(log.epsilons),
        history=tuple((e.result.rect.as_tuple(), e.result.score, e.result.success) for e in session.history),
        verification=verification,
        objective=objective.name,
        centre_trials_used=0 if finish is None else finish.trials_used,
        centre_moves=0 if finish is None else finish.moves,
        verification_record={} if verification is None else objective.verification_columns(verification),
        history_trials=tuple(e.trials_used for e in session.history),
        episode_ends=tuple(log.ends),
        look_spans=tuple(session.look_spans),
    )
