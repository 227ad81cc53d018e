"""Judging every candidate against judging until the first success, side by side on the same objects.

Each of the random-URDF objects ``--first`` … ``--first + --objects - 1`` is evaluated twice in one worker
process, back to back (which way goes first alternates from object to object): in the realistic world under
the robust objective, once estimating every candidate and once estimating them in the order of their 3-trial
results until one succeeds (``evaluate_object(judging=Judging.UNTIL_SUCCESS)``, what ``grasprefine run`` does
when it refines the ungraspable only). Only the judging is timed (``ObjectEvaluation.seconds["robust"]``). The
two must give every object the same class, the second must estimate exactly the candidates up to the first
success in that order, and every estimate made must be the same; the script says whether they did.

    python benchmarks/candidate_judging.py --objects 40 --workers 2

Prints Markdown tables for ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from grasprefine.evaluation import Judging, ObjectClass, ObjectEvaluation, evaluate_object, judging_order
from grasprefine.objectives import RobustObjective
from grasprefine.sim import SimConfig


@dataclass(frozen=True)
class JudgingCost:
    """One way of judging one object's candidates: what it concluded and what it cost."""

    object_class: str
    candidates: int
    estimated: int
    samples: int
    seconds: float


@dataclass(frozen=True)
class Pair:
    """One object judged both ways, and whether they agree."""

    name: str
    every: JudgingCost
    until: JudgingCost
    same_class: bool
    same_estimates: bool


def _judging(evaluation: ObjectEvaluation) -> JudgingCost:
    made = [j for j in evaluation.judgements if j is not None]
    return JudgingCost(
        str(evaluation.object_class),
        len(evaluation.candidates),
        len(made),
        sum(j.samples for j in made),
        evaluation.seconds.get(RobustObjective.name, 0.0),
    )


def judge_both_ways(index: int) -> Pair:
    """Object ``urdfs:index`` evaluated estimating every candidate and until the first success (one worker)."""
    name = f"urdfs:{index}"
    evaluations = {}
    for every in (True, False) if index % 2 == 0 else (False, True):
        evaluations[every], _, _ = evaluate_object(
            name,
            workers=1,
            sim_config=SimConfig(world="realistic"),
            objective=RobustObjective(),
            judging=Judging.EVERY if every else Judging.UNTIL_SUCCESS,
        )
    every, until = evaluations[True], evaluations[False]
    order = judging_order(every.results)
    first = next((k for k, i in enumerate(order) if every.judgements[i].success), len(order) - 1)
    judged = [i for i, u in enumerate(until.judgements) if u is not None]
    same_estimates = sorted(judged) == sorted(order[: first + 1]) and all(
        until.judgements[i].to_dict() == every.judgements[i].to_dict() for i in judged
    )
    return Pair(name, _judging(every), _judging(until), every.object_class is until.object_class, same_estimates)


def _table(pairs: list[Pair]) -> list[str]:
    lines = [
        "| judging | objects with candidates | candidates estimated / all | samples | judging seconds (sum) | "
        "median judging seconds per object |",
        "|---|---|---|---|---|---|",
    ]
    judged = [p for p in pairs if p.every.candidates]
    for label, pick in (("every candidate", lambda p: p.every), ("until the first success", lambda p: p.until)):
        runs = [pick(p) for p in judged]
        lines.append(
            f"| {label} | {len(runs)} | {sum(r.estimated for r in runs)}/{sum(r.candidates for r in runs)} | "
            f"{sum(r.samples for r in runs):,} | {sum(r.seconds for r in runs):.1f} | "
            f"{statistics.median(r.seconds for r in runs):.2f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--first", type=int, default=0, help="first urdfs object (default 0)")
    parser.add_argument("--objects", type=int, default=40, help="urdfs objects (default 40)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="worker processes (default: one per core)")
    args = parser.parse_args()
    indices = range(args.first, args.first + args.objects)
    with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
        pairs = list(pool.map(judge_both_ways, indices))
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.workers} workers; "
        f"urdfs {indices.start}–{indices.stop - 1}"
    )
    print()
    print("\n".join(_table(pairs)))
    judged = [p for p in pairs if p.every.candidates]
    every_s, until_s = sum(p.every.seconds for p in judged), sum(p.until.seconds for p in judged)
    graspable = [p for p in judged if p.every.object_class == ObjectClass.GRASPABLE]
    print()
    print(f"- judging time until the first success ÷ every candidate: {until_s / every_s:.2f} (sums, same objects)")
    print(
        f"- per graspable object ({len(graspable)}), until ÷ every: median "
        f"{statistics.median(p.until.seconds / p.every.seconds for p in graspable):.2f}"
        if graspable
        else "- no graspable object"
    )
    print(f"- same class: {sum(p.same_class for p in pairs)}/{len(pairs)} objects")
    print(
        "- the candidates up to the first success estimated, each equal to judging all: "
        f"{sum(p.same_estimates for p in pairs)}/{len(pairs)} objects"
    )
    classes = sorted({p.every.object_class for p in pairs})
    print(f"- classes: {', '.join(f'{c} {sum(p.every.object_class == c for p in pairs)}' for c in classes)}")


if __name__ == "__main__":
    main()
