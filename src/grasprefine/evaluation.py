"""Candidate evaluation of one object: render, label, try every candidate N times, classify the object.

Classes (the bookkeeping of the paper's §II-B and §IV):

* ``excluded_too_wide``: no direction of the object fits the gripper's maximum opening;
* ``graspable``: some geometric candidate succeeds (``paper``: in all N trials; ``robust``: a robust success);
* ``ungraspable_geometry``: candidates exist, none succeeds (the refiner's work);
* ``no_candidates``: the labeller proposes nothing (the reason is kept);
* ``error``: the object could not be loaded or simulated (the reason is kept).

The class follows the objective's judgements (:meth:`~grasprefine.objectives.Objective.judge_candidates`).
Under the ``robust`` objective a candidate's judgement is its sequential robust estimate (samples ``0 …``,
seeded by the run's seed), and the class follows the robust successes. Each estimate draws its own samples,
whatever was judged before it, so an objective that charges simulation for its judgements may judge only as
many candidates as the caller needs (:class:`Judging`): every one; in the order of their N-trial results
(:func:`judging_order`) until one succeeds, for the class; or in a seeded random order (:func:`drawn_order`)
until one has succeeded and one failed, for the class and a failed candidate drawn uniformly. Every estimate
made is the one judging all would make, and the candidates not needed keep no judgement.
The N-trial results are kept under every objective:
they cost 3 trials per candidate against 10–50 samples, and they are what the candidates and trials tables
hold under both objectives. They are not a prefix of the robust samples (those perturb the object, its
material and the execution far more than the paper's ±1 mm, ±1°, ±10 % trials), so the two are reported side
by side, never merged.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from grasprefine.labeling import Candidate, LabelerConfig, LabelResult, label_image
from grasprefine.objectives import TRIALS, Judgement, Objective, PaperObjective, TrialContext
from grasprefine.objects import ObjectConfig
from grasprefine.sim import Engine, SimConfig, make_engine
from grasprefine.types import GraspRefineError, GraspResult


class ObjectClass(StrEnum):
    """What candidate evaluation concludes about an object."""

    GRASPABLE = "graspable"
    UNGRASPABLE_GEOMETRY = "ungraspable_geometry"
    NO_CANDIDATES = "no_candidates"
    EXCLUDED_TOO_WIDE = "excluded_too_wide"
    ERROR = "error"


class Judging(StrEnum):
    """Which candidates an objective that judges by more than the N trials (``robust``) judges; one that judges
    by them (``paper``) has every judgement for free."""

    EVERY = "every"
    """Every candidate."""
    UNTIL_SUCCESS = "until_success"
    """In :func:`judging_order` until one succeeds: enough for the object's class."""
    UNTIL_SUCCESS_AND_FAILURE = "until_success_and_failure"
    """In :func:`drawn_order` until one has succeeded and one failed: enough for the class and for a failed
    candidate drawn uniformly at random (the order's first failure), what a run that refines a failed candidate
    of every object needs."""


@dataclass(frozen=True)
class ObjectEvaluation:
    """Every candidate of one object with its trials, and the object's class.

    Attributes:
        object: the object specification.
        object_class: the conclusion.
        reason: why the object is excluded, has no candidates or failed; empty otherwise.
        candidates: the labeller's candidates, in its order.
        results: one grasp result (N trials) per candidate, same order.
        seconds: wall time of each stage (``setup``, ``label``, ``trials``, and the objective's name when it
            judges by more than the N trials, e.g. ``robust``), seconds.
        objective: the name of the objective the class follows.
        judgements: the objective's judgement of each candidate, same order, when it judges by more than the
            N trials (``robust``: the robust estimates); empty when it judges by them (``paper``). None for a
            candidate left unjudged because the judgements before it were enough (:class:`Judging`).
        judged_order: the candidates the objective judged one at a time, in the order it judged them
            (:func:`judging_order` or :func:`drawn_order`, up to the last one needed); empty where it judged
            them all at once or by the N trials.
    """

    object: str
    object_class: ObjectClass
    reason: str = ""
    candidates: tuple[Candidate, ...] = ()
    results: tuple[GraspResult, ...] = ()
    seconds: dict[str, float] = field(default_factory=dict)
    objective: str = PaperObjective.name
    judgements: tuple[Judgement | None, ...] = ()
    judged_order: tuple[int, ...] = ()

    @property
    def judged(self) -> tuple[Judgement | None, ...]:
        """Per candidate, what the objective judges it by: its judgement (None: not judged), or the N-trial
        result."""
        return self.judgements or self.results

    @property
    def best_index(self) -> int | None:
        """Index of the highest-scoring judged candidate under the objective (None without candidates)."""
        judged = self.judged
        indices = [i for i, judgement in enumerate(judged) if judgement is not None]
        if not indices:
            return None
        return max(indices, key=lambda i: judged[i].score)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary; each candidate's judgement, when the objective judges by more than the N
        trials, under the objective's name (``"robust"``: the robust estimate)."""
        candidates = [
            {
                **c.to_dict(),
                "success": r.success,
                "score": r.score,
                "outcomes": [str(t.outcome) for t in r.trials],
                "lost_in": [t.lost_in for t in r.trials],
            }
            for c, r in zip(self.candidates, self.results, strict=True)
        ]
        for entry, judgement in zip(candidates, self.judgements, strict=False):
            if judgement is not None:
                entry[self.objective] = judgement.to_dict()
        return {
            "object": self.object,
            "class": str(self.object_class),
            "reason": self.reason,
            "objective": self.objective,
            "best_index": self.best_index,
            "seconds": self.seconds,
            "candidates": candidates,
        }


def label_simulator_image(sim: Engine, config: LabelerConfig | None = None, seed: int = 0) -> LabelResult:
    """Run the labeller on the overhead depth image as the world's sensor reports it (exact under ``paper``;
    noise drawn with ``seed``), never on the ground-truth mask."""
    gripper = sim.config.gripper
    return label_image(sim.sensed_depth(seed), sim.camera, gripper.max_opening, gripper.pad_size, config)


def evaluate_object(
    spec: str,
    trials: int = TRIALS,
    seed: int = 0,
    workers: int | None = None,
    sim_config: SimConfig | None = None,
    labeler_config: LabelerConfig | None = None,
    object_config: ObjectConfig | None = None,
    objective: Objective | None = None,
    judging: Judging = Judging.EVERY,
    order_rng: np.random.Generator | None = None,
) -> tuple[ObjectEvaluation, Engine | None, LabelResult | None]:
    """Render, label and evaluate every candidate of ``spec`` in the engine ``sim_config.engine``, try each
    ``trials`` times, and classify the object under ``objective`` (default: the paper's, with ``trials``);
    never raises for a bad object. ``judging`` says which candidates the objective judges (:class:`Judging`;
    the same class whichever, for a fraction of the cost where few are needed); ``order_rng`` is the generator of
    :func:`drawn_order` under :attr:`Judging.UNTIL_SUCCESS_AND_FAILURE`.

    Returns:
        The evaluation, and the engine and label result (None where the object failed before them) for
        callers that draw overlays or go on to refine.

    Raises:
        ValueError: :attr:`Judging.UNTIL_SUCCESS_AND_FAILURE` without ``order_rng``.
    """
    if judging is Judging.UNTIL_SUCCESS_AND_FAILURE and order_rng is None:
        raise ValueError("judging until a success and a failure needs the generator of the drawn order (order_rng)")
    objective = objective or PaperObjective(trials)
    started = time.perf_counter()
    try:
        sim = make_engine(spec, sim_config, object_config)
    except GraspRefineError as error:
        return ObjectEvaluation(spec, ObjectClass.ERROR, str(error)), None, None
    seconds = {"setup": time.perf_counter() - started}
    if sim.exceeds_gripper:
        opening_mm = sim.config.gripper.max_opening * 1000
        reason = f"narrowest width {sim.min_width_m * 1000:.0f} mm exceeds the {opening_mm:.0f} mm opening"
        return ObjectEvaluation(spec, ObjectClass.EXCLUDED_TOO_WIDE, reason, seconds=seconds), sim, None
    started = time.perf_counter()
    labels = label_simulator_image(sim, labeler_config, seed)
    seconds["label"] = time.perf_counter() - started
    if not labels.candidates:
        return ObjectEvaluation(spec, ObjectClass.NO_CANDIDATES, labels.reason, seconds=seconds), sim, labels
    started = time.perf_counter()
    results = sim.evaluate_many([c.rect for c in labels.candidates], trials=trials, seed=seed, workers=workers)
    seconds["trials"] = time.perf_counter() - started
    started = time.perf_counter()
    context = TrialContext(sim, seed, workers)
    judgements, judged_order = _judge(objective, context, results, judging, order_rng)
    if judgements:
        seconds[objective.name] = time.perf_counter() - started
    judged = judgements or results
    succeeded = any(r is not None and r.success for r in judged)
    object_class = ObjectClass.GRASPABLE if succeeded else ObjectClass.UNGRASPABLE_GEOMETRY
    candidates = tuple(labels.candidates)
    # The paper's "no candidates" stays visible when the fallback stood in for the published checks.
    reason = "" if labels.has_strict_candidates else f"fallback candidates only ({labels.reason})"
    evaluation = ObjectEvaluation(
        spec, object_class, reason, candidates, tuple(results), seconds, objective.name, judgements, judged_order
    )
    return evaluation, sim, labels


def judging_order(results: Sequence[GraspResult]) -> list[int]:
    """Candidate indices, the likeliest to succeed under any objective first: best first by the paper's rank of
    their N-trial results (:meth:`PaperObjective.rank`: those that succeeded in all N trials before those that
    did not, each group by mean trial score), ties in the labeller's order."""
    rank = PaperObjective().rank
    return sorted(range(len(results)), key=lambda i: rank(results[i]), reverse=True)  # stable: ties keep order


def drawn_order(count: int, draw: np.random.Generator) -> list[int]:
    """The indices ``0 … count-1`` in a random order drawn one at a time: each next index is the
    ``draw.integers(len(left))``-th of those left. Its first failed candidate is a uniform draw among the failed
    ones; where every candidate failed, it is the ``draw.integers(count)``-th, the draw made among the failed
    candidates of an object judged in full."""
    left, order = list(range(count)), []
    while left:
        order.append(left.pop(int(draw.integers(len(left)))))
    return order


def _judge(
    objective: Objective,
    context: TrialContext,
    results: Sequence[GraspResult],
    judging: Judging,
    order_rng: np.random.Generator | None,
) -> tuple[tuple[Judgement | None, ...], tuple[int, ...]]:
    """The objective's judgements of the candidates ``judging`` asks for, None for the others (:class:`Judging`;
    ``order_rng`` given under :attr:`Judging.UNTIL_SUCCESS_AND_FAILURE`), and the candidates it judged one at a
    time in the order it judged them; both empty when the objective judges by the N trials."""
    if judging is Judging.EVERY:
        return objective.judge_candidates(context, results), ()
    drawn = judging is Judging.UNTIL_SUCCESS_AND_FAILURE
    order = drawn_order(len(results), order_rng) if drawn else judging_order(results)
    judgements: list[Judgement | None] = [None] * len(results)
    outcomes: set[bool] = set()
    judged_order: list[int] = []
    for index in order:
        judged = objective.judge_candidates(context, [results[index]])
        if not judged:
            return (), ()
        judgements[index] = judged[0]
        judged_order.append(index)
        outcomes.add(judged[0].success)
        if True in outcomes and (False in outcomes or not drawn):
            break
    return tuple(judgements), tuple(judged_order)
