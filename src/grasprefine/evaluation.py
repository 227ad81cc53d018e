"""Candidate evaluation of one object: render, label, try every candidate N times, classify the object.

Classes (the bookkeeping of the paper's §II-B and §IV):

* ``excluded_too_wide``: no direction of the object fits the gripper's maximum opening;
* ``graspable``: some geometric candidate succeeds (``paper``: in all N trials; ``robust``: a robust success);
* ``ungraspable_geometry``: candidates exist, none succeeds (the refiner's work);
* ``no_candidates``: the labeller proposes nothing (the reason is kept);
* ``error``: the object could not be loaded or simulated (the reason is kept).

The class follows the objective's judgements (:meth:`~grasprefine.objectives.Objective.judge_candidates`).
Under the ``robust`` objective every candidate gets its sequential robust estimate (samples ``0 …``, seeded by
the run's seed), and the class follows the robust successes. Where only the class is wanted
(``judge_every_candidate=False``), the candidates are judged one by one in the order of their N-trial results
(:func:`judging_order`) until one succeeds: each estimate draws its own samples, whatever was judged before
it, so the class and every estimate made are those of judging all, and the candidates after the first success
keep no judgement. The N-trial results are kept under every objective:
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
            candidate left unjudged because an earlier one in :func:`judging_order` succeeded.
    """

    object: str
    object_class: ObjectClass
    reason: str = ""
    candidates: tuple[Candidate, ...] = ()
    results: tuple[GraspResult, ...] = ()
    seconds: dict[str, float] = field(default_factory=dict)
    objective: str = PaperObjective.name
    judgements: tuple[Judgement | None, ...] = ()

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
    judge_every_candidate: bool = True,
) -> tuple[ObjectEvaluation, Engine | None, LabelResult | None]:
    """Render, label and evaluate every candidate of ``spec`` in the engine ``sim_config.engine``, try each
    ``trials`` times, and classify the object under ``objective`` (default: the paper's, with ``trials``);
    never raises for a bad object. With ``judge_every_candidate=False`` the objective judges the candidates
    in :func:`judging_order` until one succeeds (the same class, for a fraction of the cost where the first
    candidates succeed).

    Returns:
        The evaluation, and the engine and label result (None where the object failed before them) for
        callers that draw overlays or go on to refine.
    """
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
    if judge_every_candidate:
        judgements: tuple[Judgement | None, ...] = objective.judge_candidates(context, results)
    else:
        judgements = _judge_until_success(objective, context, results)
    if judgements:
        seconds[objective.name] = time.perf_counter() - started
    judged = judgements or results
    succeeded = any(r is not None and r.success for r in judged)
    object_class = ObjectClass.GRASPABLE if succeeded else ObjectClass.UNGRASPABLE_GEOMETRY
    candidates = tuple(labels.candidates)
    # The paper's "no candidates" stays visible when the fallback stood in for the published checks.
    reason = "" if labels.has_strict_candidates else f"fallback candidates only ({labels.reason})"
    evaluation = ObjectEvaluation(
        spec, object_class, reason, candidates, tuple(results), seconds, objective.name, judgements
    )
    return evaluation, sim, labels


def judging_order(results: Sequence[GraspResult]) -> list[int]:
    """Candidate indices, the likeliest to succeed under any objective first: best first by the paper's rank of
    their N-trial results (:meth:`PaperObjective.rank`: those that succeeded in all N trials before those that
    did not, each group by mean trial score), ties in the labeller's order."""
    rank = PaperObjective().rank
    return sorted(range(len(results)), key=lambda i: rank(results[i]), reverse=True)  # stable: ties keep order


def _judge_until_success(
    objective: Objective, context: TrialContext, results: Sequence[GraspResult]
) -> tuple[Judgement | None, ...]:
    """The objective's judgements of the candidates in :func:`judging_order`, up to and including the first
    success; None for the candidates after it; empty when the objective judges by the N trials."""
    judgements: list[Judgement | None] = [None] * len(results)
    for index in judging_order(results):
        judged = objective.judge_candidates(context, [results[index]])
        if not judged:
            return ()
        judgements[index] = judged[0]
        if judged[0].success:
            break
    return tuple(judgements)
