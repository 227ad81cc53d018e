"""The centre phase of a robust refinement: move the best grasp away from the edge of the success region.

A search under the ``robust`` objective stops at its first confident robust success, which can still lie near
the edge of the region of good grasps. The centre phase climbs from that grasp over the lattice's 8 moves
(Table I, around the best grasp), first improvement in move order: a move is taken when it raises
``(successes, mean score)`` over the same first ``centre_samples`` samples, a fixed set so that every
estimate of the phase is comparable (the samples the search drew are cached and free). It ends when no move
improves or the next estimate, with the confirmation below, could exceed ``centre_budget`` simulated samples.
Climbing on one small sample set can pick a grasp that was lucky on it, so (with ``confirm``) the grasp it ends
on is confirmed on its own fresh samples like a search's success: kept when the confirmation is a confident
robust success (the stop rule), else the search's grasp is kept. It is the same for every refiner that has it (the
robust objective's :meth:`~grasprefine.objectives.robust.RobustObjective.finish`, which
:func:`~grasprefine.agents.run_refiner` calls unless the refiner's ``finishes`` is False: the learned
refiner's by default) and deterministic.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from grasprefine.lattice import MOVES, GraspLattice
from grasprefine.objectives.base import TrialContext

if TYPE_CHECKING:
    from grasprefine.objectives.robust import RobustCache, RobustEstimate, RobustObjective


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


def centre(
    objective: RobustObjective, context: TrialContext, lattice: GraspLattice, best: RobustEstimate, cache: RobustCache
) -> CentreResult:
    """Climb from the search's ``best`` grasp as the module describes, on ``lattice``'s moves and bounds (the
    session's); no session budget is charged."""
    config = objective.config
    samples, budget = config.centre_samples, config.centre_budget
    reserve = config.max_samples if config.confirm else 0  # room for the confirmation of where the climb ends
    lattice = dataclasses.replace(lattice, start=best.rect)
    current_offsets = np.zeros(4, dtype=np.int64)
    start = current = objective.fixed_estimate(context, best.rect, samples, cache)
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
            estimate = objective.fixed_estimate(context, lattice.rect(offsets), samples, cache)
            used += estimate.simulated
            evaluations += 1
            if _key(estimate) > _key(current):
                current, current_offsets, moves, improved = estimate, offsets, moves + 1, True
                order = [action, *(a for a in MOVES if a is not action)]
                break
    if not moves or not config.confirm:
        return CentreResult(start, current, moves, evaluations, used, None, current if moves else best)
    confirmation = objective.confirmation(context, current.rect, cache)
    kept = confirmation if objective.meets_stop(confirmation) else best
    return CentreResult(start, current, moves, evaluations + 1, used + confirmation.simulated, confirmation, kept)
