"""A finished run's refinements made again with other refiners or budgets, from the run's own start grasps.

Which refiner rescues how many of a run's objects at which budget, without evaluating their candidates again:
each (object, refiner, budget) is one refinement exactly as the run makes it
(:func:`grasprefine.pipeline.tasks.refine_start`): the object settled and imaged under the run's simulator
settings, the run's failed start grasp, a session seeded with the run's seed, the refiner's seed drawn for its
place in the run's refiner list (a refiner the run did not use takes the next place), the objective's centre
phase and fresh verification. At the run's own budget it gives the run's rows (``--check`` compares them).

    python benchmarks/rerefine.py --run runs/default300 --refiners cem:3000 learned:3000 --workers 2 \\
        --out out/rerefine-300

The run folder is only read. Rows go to OUT/rows.jsonl as they finish (a second call skips those done) and a
Markdown table for ``docs/benchmarks.md`` is printed: per refiner and budget, the refined objects of the
run's refinement set (for ``refine = ungraspable``, its objects ungraspable by geometry) that verify a robust
success, with the 95 % Wilson interval, beside the run's own.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from grasprefine.agents import REFINERS
from grasprefine.pipeline import RunConfig, open_run
from grasprefine.pipeline.tasks import refine_start
from grasprefine.sim import make_engine
from grasprefine.stats import wilson_interval
from grasprefine.store import RefinementRow
from grasprefine.types import GraspRect

COMPARED = ("verified_success", "trials_used", "centre_trials_used", "verify_successes", "best_x", "best_y")
"""The columns ``--check`` requires to equal the run's (the outcome, the samples spent, and where it ended)."""


def parse_refiner(text: str) -> tuple[str, int | None]:
    """``NAME`` or ``NAME:BUDGET`` (budget None: the run's)."""
    name, _, budget = text.partition(":")
    if name not in REFINERS:
        raise argparse.ArgumentTypeError(f"{text!r}: no refiner {name!r}; choose one of {', '.join(REFINERS)}")
    if budget and not (budget.isdigit() and int(budget) > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: the budget must be a positive whole number of samples")
    return name, int(budget) if budget else None


def _refine(job: tuple[RunConfig, str, GraspRect, str]) -> dict[str, Any]:
    """One refinement of ``(run settings at the budget wanted, object, start grasp, refiner)``; an error is
    recorded, not raised."""
    config, name, start, refiner = job
    started = time.perf_counter()
    order = list(config.refiners) + [r for r in REFINERS if r not in config.refiners]
    record: dict[str, Any] = {"object": name, "refiner": refiner, "budget": config.budget}
    try:
        sim = make_engine(name, config.sim)
        result = refine_start(sim, name, start, config, config.make_objective(), refiner, order.index(refiner) + 1)
    except Exception as error:  # one failure is recorded against its refinement; the others go on
        return record | {"error": f"{type(error).__name__}: {error}", "wall_s": time.perf_counter() - started}
    return record | dataclasses.asdict(RefinementRow.of(result)) | {"wall_s": time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="finished run folder (read only)")
    parser.add_argument(
        "--refiners", type=parse_refiner, nargs="+", required=True, help="NAME or NAME:BUDGET (samples)"
    )
    parser.add_argument("--objects", nargs="*", help="only these of the run's refined objects")
    parser.add_argument("--workers", type=int, default=2, help="refinements run side by side (processes)")
    parser.add_argument("--check", action="store_true", help="require the run's rows where refiner and budget match")
    parser.add_argument("--out", type=Path, required=True, help="folder of rows.jsonl")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers {args.workers}: must be at least 1")

    with open_run(args.run) as run:
        config = run.config
        stored = {(r.object, r.refiner): r for r in run.store.read(RefinementRow)}
    objects = sorted({name for name, _ in stored})
    if args.objects:
        unknown = sorted(set(args.objects) - set(objects))
        if unknown:
            parser.error(f"--objects {' '.join(unknown)}: not refined in {args.run}")
        objects = sorted(args.objects)
    wanted = [(refiner, budget or config.budget) for refiner, budget in args.refiners]
    args.out.mkdir(parents=True, exist_ok=True)
    rows_file = args.out / "rows.jsonl"
    rows = [json.loads(line) for line in rows_file.read_text().splitlines()] if rows_file.exists() else []
    done = {(r["object"], r["refiner"], r["budget"]) for r in rows}
    starts = {name: row.start for (name, _), row in stored.items()}  # one start per object, whichever refiner
    jobs = [
        (dataclasses.replace(config, budget=b), o, starts[o], r)
        for r, b in wanted
        for o in objects
        if (o, r, b) not in done
    ]
    print(f"{len(jobs)} refinements to make ({len(done)} already in {rows_file})", file=sys.stderr)
    with mp.get_context("spawn").Pool(args.workers) as pool, rows_file.open("a") as out:
        for record in pool.imap_unordered(_refine, jobs):
            out.write(json.dumps(record) + "\n")
            out.flush()
            rows.append(record)
            verdict = record.get("error") or f"verified {record['verified_success']}, {record['trials_used']} samples"
            print(f"{record['object']} {record['refiner']}:{record['budget']}: {verdict}", file=sys.stderr)

    print(f"Run {args.run}: {config.sim.world} world, {config.objective} objective, its budget {config.budget}.")
    print()
    print(
        "| refiner | budget (search samples) | rescued: verified / refined objects [95 % CI] | run's own, same "
        "objects | median search samples used | median wall per refinement (s) | errors |"
    )
    print("|---|---|---|---|---|---|---|")
    mismatches = []
    for refiner, budget in wanted:
        mine = [r for r in rows if r["refiner"] == refiner and r["budget"] == budget and r["object"] in objects]
        ok = [r for r in mine if "error" not in r]
        verified = sum(r["verified_success"] for r in ok)
        low, high = wilson_interval(verified, len(mine))
        own = [stored[(r["object"], refiner)] for r in mine if (r["object"], refiner) in stored]
        own_text = f"{sum(r.verified_success for r in own)}/{len(own)}" if own else "– (not in the run)"
        samples = statistics.median(r["trials_used"] for r in ok) if ok else None
        wall = statistics.median(r["wall_s"] for r in ok) if ok else None
        print(
            f"| {refiner} | {budget} | {verified}/{len(mine)} = {verified / max(len(mine), 1):.0%} "
            f"[{low:.0%}, {high:.0%}] | {own_text} | {samples} | {wall and round(wall, 1)} | {len(mine) - len(ok)} |"
        )
        if args.check and budget == config.budget:
            for r in ok:
                run_row = stored.get((r["object"], refiner))
                if run_row is not None and any(r[c] != getattr(run_row, c) for c in COMPARED):
                    mismatches.append(f"{r['object']} {refiner}")
    if args.check:
        print()
        print("check: every refinement at the run's budget equals the run's row" if not mismatches else "")
        if mismatches:
            sys.exit(f"check failed: {', '.join(mismatches)} differ from the run's rows")


if __name__ == "__main__":
    main()
