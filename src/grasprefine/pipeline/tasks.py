"""The per-object task of a run: evaluate every candidate, refine a failed one with each refiner, verify.

The task is a pure function of (object, configuration): every seed is derived from the run's seed and the
object's name, never from the order in which objects run, so any executor gives the same records.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from grasprefine.agents import RefinementResult, make_refiner, run_refiner
from grasprefine.evaluation import Judging, ObjectClass, ObjectEvaluation, evaluate_object
from grasprefine.objectives import Objective
from grasprefine.objects import object_seed
from grasprefine.pipeline.config import RefineMode, RunConfig
from grasprefine.refinement import RefinementSession
from grasprefine.sim import Engine
from grasprefine.store import (
    CandidateRow,
    ObjectRecord,
    RefinementErrorRow,
    RefinementRow,
    TrialRow,
    VerificationTrialRow,
    rect_columns,
)
from grasprefine.types import GraspRect

START_DRAW = 0
"""The :func:`object_rng` purpose of the draw of an object's failed start candidate (and of the order its
candidates are judged in when a run refines the ``failed`` ones)."""


def object_rng(config: RunConfig, name: str, purpose: int) -> np.random.Generator:
    """A generator for ``purpose`` on object ``name``, independent of the order objects run in and of the folder
    its file is named from (:func:`~grasprefine.objects.object_seed`)."""
    return np.random.default_rng(np.random.SeedSequence([config.seed, object_seed(name), purpose]))


def process_object(position: int, name: str, config: RunConfig) -> ObjectRecord:
    """Run every stage for one object and return what the store keeps; never raises for a bad object."""
    try:
        return _process(position, name, config)
    except Exception as error:  # any failure of one object is recorded, and the run goes on
        return ObjectRecord(name, position, ObjectClass.ERROR, f"{type(error).__name__}: {error}")


def _process(position: int, name: str, config: RunConfig) -> ObjectRecord:
    objective = config.make_objective()
    evaluation, sim, _ = evaluate_object(
        name,
        trials=config.trials,
        seed=config.seed,
        workers=1,
        sim_config=config.sim,
        labeler_config=config.labeler,
        objective=objective,
        judging=config.judging,
        order_rng=object_rng(config, name, START_DRAW),
    )
    record = ObjectRecord(
        name=name,
        position=position,
        object_class=evaluation.object_class,
        reason=evaluation.reason,
        min_width_m=None if sim is None else float(sim.min_width_m),
        seconds=_stage_seconds(evaluation.seconds, objective),
        image_png=None if sim is None else _png(sim.image.rgb),
    )
    _add_candidates(record, evaluation, objective)
    start_index = start_candidate(evaluation, config, name)
    if sim is not None and start_index is not None:
        started = time.perf_counter()
        _refine(record, sim, evaluation, start_index, config, objective)
        record.seconds["refine"] = time.perf_counter() - started
    return record


def _stage_seconds(seconds: dict[str, float], objective: Objective) -> dict[str, float]:
    """The evaluation's stage timings as the store names them: the objective's own judging of the candidates
    (under its name, e.g. ``robust``) as ``judge``."""
    stages = dict(seconds)
    if objective.name in stages:
        stages["judge"] = stages.pop(objective.name)
    return stages


def _png(rgb: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return encoded.tobytes() if ok else b""


def _add_candidates(record: ObjectRecord, evaluation: ObjectEvaluation, objective: Objective) -> None:
    judgements = evaluation.judgements or (None,) * len(evaluation.candidates)
    for index, (candidate, result, judgement) in enumerate(
        zip(evaluation.candidates, evaluation.results, judgements, strict=True)
    ):
        features = candidate.to_dict()
        features.pop("rect")
        record.candidates.append(
            CandidateRow(
                record.name,
                index,
                **rect_columns(candidate.rect),
                features=features,
                success=result.success,
                score=result.score,
                **objective.candidate_columns(judgement),
            )
        )
        for trial_index, trial in enumerate(result.trials):
            record.trials.append(
                TrialRow(
                    record.name,
                    index,
                    trial_index,
                    trial.success,
                    str(trial.outcome),
                    trial.rotation_deg,
                    trial.score,
                    trial.lift_m,
                    trial.sim_error,
                    trial.lost_in,
                )
            )


def start_candidate(evaluation: ObjectEvaluation, config: RunConfig, name: str) -> int | None:
    """The failed candidate (under the run's objective) to refine, drawn uniformly at random (seeded), or None if
    the object is not refined.

    Among candidates judged in full (the N trials judge them, or the objective judged every one) the draw is the
    ``integers(len(failed))``-th failed candidate; among candidates judged in a drawn order until a success and
    a failure (:attr:`~grasprefine.pipeline.config.RunConfig.judging`), it is the first failure of the order they
    were judged in (``evaluation.judged_order``), the same draw where every candidate failed
    (:func:`~grasprefine.evaluation.drawn_order`)."""
    eligible = evaluation.object_class is ObjectClass.UNGRASPABLE_GEOMETRY or (
        config.refine == RefineMode.FAILED and evaluation.object_class is ObjectClass.GRASPABLE
    )
    failed = [i for i, result in enumerate(evaluation.judged) if result is not None and not result.success]
    if not eligible or not failed:
        return None
    if evaluation.judged_order and config.judging is Judging.UNTIL_SUCCESS_AND_FAILURE:
        return next(i for i in evaluation.judged_order if i in failed)
    return failed[int(object_rng(config, name, START_DRAW).integers(len(failed)))]


def refine_start(
    sim: Engine,
    name: str,
    start: GraspRect,
    config: RunConfig,
    objective: Objective,
    refiner_name: str,
    number: int,
) -> RefinementResult:
    """One refiner's refinement (with its verification) of the start grasp ``start`` of object ``name``, as a run
    makes it: a session seeded with the run's seed at the run's budget, on one thread, and the refiner's seed
    drawn for its place ``number`` (1-based) in ``config.refiners``."""
    session = RefinementSession(sim, start, objective, seed=config.seed, budget=config.budget, workers=1)
    refiner = make_refiner(refiner_name, config.refiner_config(refiner_name))
    return run_refiner(refiner, session, seed=int(object_rng(config, name, number).integers(2**31)))


def _refine(
    record: ObjectRecord,
    sim: Engine,
    evaluation: ObjectEvaluation,
    start_index: int,
    config: RunConfig,
    objective: Objective,
) -> None:
    start = evaluation.candidates[start_index].rect
    for number, refiner_name in enumerate(config.refiners, start=1):
        try:
            result = refine_start(sim, record.name, start, config, objective, refiner_name, number)
        except Exception as error:  # one refiner's failure is recorded against it; the others still run
            record.refinement_errors.append(
                RefinementErrorRow(record.name, refiner_name, f"{type(error).__name__}: {error}")
            )
            continue
        record.refinements.append(RefinementRow.of(result))
        for trial_index, trial in enumerate(result.verification.trials):
            record.verification_trials.append(
                VerificationTrialRow(
                    record.name,
                    refiner_name,
                    trial_index,
                    trial.success,
                    str(trial.outcome),
                    trial.rotation_deg,
                    trial.score,
                    trial.lost_in,
                )
            )
