"""The centre phase of a robust refinement: move the best grasp away from the edge of the success region.

A search under the ``robust`` objective stops at its first confident robust success, which can still lie near
the edge of the region of good grasps. The centre phase climbs from that grasp over the lattice's 8 moves
(Table I, around the best grasp), first improvement in move order: a move is taken when it raises
``(successes, mean score)`` over the same first ``centre_samples`` samples, a fixed set so that every
estimate of the phase is comparable (the samples the search drew are cached and free). It ends when no move
improves or the next estimate, with the confirmation below, could exceed ``centre_budget`` simulated samples.
Climbing on one small sample set can pick a grasp that was lucky on it, so (with ``confirm``) the grasp it ends
on is confirmed on its own fresh samples like a search's success: kept when the confirmation is a confident
robust success (the stop rule), else the search's grasp is kept. It is the same for every refiner
(:func:`~grasprefine.agents.run_refiner` runs it) and deterministic.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from grasprefine.refinement.lattice import MOVES
from grasprefine.refinement.session import RefinementSession, meets_stop
from grasprefine.robust import RobustEstimate


@dataclass(frozen=True)
class CentreResult:
    """What the centre phase did.

    Attributes:
        start: the search's best grasp, estimated over the phase's fixed samples.
        climbed: the grasp the climb ended on, over the same samples (``start`` when no move improved).
        moves: moves the climb took.
        evaluations: estimates made, ``start`` and the confirmation included.
        trials_used: samples the phase simulated (cached ones free), at most ``centre_budget``.
        confirmation: the climbed grasp's confirmation (None: no move, or ``confirm`` off).
        best: what the refinement returns: the climbed grasp's confirmation when it meets the stop rule, the
            search's best grasp (its confirmed estimate) when it does not, ``climbed`` without ``confirm``.
    """

    start: RobustEstimate
    climbed: RobustEstimate
    moves: int
    evaluations: int
    trials_used: int
    confirmation: RobustEstimate | None
    best: RobustEstimate

    @property
    def kept_moves(self) -> int:
        """Moves of the returned grasp from the search's: ``moves``, or 0 when its confirmation failed."""
        return self.moves if self.best.rect == self.climbed.rect else 0


def _key(estimate: RobustEstimate) -> tuple[int, float]:
    return (estimate.successes, estimate.mean_score)


def centre(session: RefinementSession) -> CentreResult:
    """Climb from ``session.best`` as the module describes; ``session``'s budget is not charged."""
    config = session.robust
    samples, budget = config.centre_samples, config.centre_budget
    reserve = config.max_samples if config.confirm else 0  # room for the confirmation of where the climb ends
    lattice = dataclasses.replace(session.lattice(), start=session.best.rect)
    current_offsets = np.zeros(4, dtype=np.int64)
    start = current = session.fixed_estimate(session.best.rect, samples)
    used, moves, evaluations = start.simulated, 0, 1
    seen = {tuple(current_offsets)}
    order, improved = list(MOVES), True
    while improved:
        improved = False
        for action in order:
            offsets = lattice.step(current_offsets, int(action))
            if tuple(offsets) in seen:
                continue
            if used + samples + reserve > budget:  # improved is still False: the climb ends
                break
            seen.add(tuple(offsets))
            estimate = session.fixed_estimate(lattice.rect(offsets), samples)
            used += estimate.simulated
            evaluations += 1
            if _key(estimate) > _key(current):
                current, current_offsets, moves, improved = estimate, offsets, moves + 1, True
                order = [action, *(a for a in MOVES if a is not action)]
                break
    if not moves or not config.confirm:
        return CentreResult(start, current, moves, evaluations, used, None, current if moves else session.best)
    confirmation = session.confirmation(current.rect)
    best = confirmation if meets_stop(confirmation, session.stop_score) else session.best
    return CentreResult(start, current, moves, evaluations + 1, used + confirmation.simulated, confirmation, best)
