"""A finished run's refinements made again with other refiners or budgets, from the run's own start grasps.

Which refiner rescues how many of a run's objects at which budget, without evaluating their candidates again:
each (object, refiner, budget) is one refinement exactly as the run makes it
(:func:`grasprefine.pipeline.tasks.refine_start`): the object settled and imaged under the run's simulator
settings, the run's failed start grasp, a session seeded with the run's seed, the refiner's seed drawn for its
place in the run's refiner list (refiners the run did not use follow it, in the order given here), the
objective's centre phase and fresh verification. At the run's own budget it gives the run's rows: ``--check``
requires every column but the wall time to be equal.

    python benchmarks/rerefine.py --run runs/default300 --refiners cem:3000 learned:3000 --workers 2 \\
        --out out/rerefine-300

``--seed-as NAME`` seeds every refiner as the run seeded NAME: a refiner the run did not use, seeded as the
first of the run's list, refines as it would in a new run that lists it first. ``--no-learned-confirm`` (or
``--learned-confirm``) sets the learned refiner's ``confirm`` instead of taking the run's, and
``--no-learned-centre`` (or ``--learned-centre``) its ``centre`` (a run saved before those settings existed
confirmed and centred).

The run folder is only read. Rows go to OUT/rows.jsonl as they finish; a second call with the same run and
OUT makes only what is missing (refinements that raised are made again). A Markdown table for
``docs/benchmarks.md`` is printed: per refiner and budget, how many of the run's refined objects (for
``refine = ungraspable`` its objects ungraspable by geometry) verify a success, beside the run's own rate at
its budget on the same objects, how many met the stop rule, which were not verified (with their verified
robust success) and the samples spent in all; a refinement that raised counts in the denominator as not
verified.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import multiprocessing as mp
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from grasprefine.agents import parse_refiner_budget
from grasprefine.pipeline import RunConfig, open_run
from grasprefine.pipeline.tasks import refine_start
from grasprefine.report.summary import rate
from grasprefine.sim import make_engine
from grasprefine.store import RefinementErrorRow, RefinementRow
from grasprefine.types import GraspRect

UNCHECKED = ("wall_s",)
"""The only column ``--check`` lets differ from the run's (the time a refinement took)."""


def parse_refiner(text: str) -> tuple[str, int | None]:
    """``NAME`` or ``NAME:BUDGET`` (budget None: the run's)."""
    try:
        return parse_refiner_budget(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _refine(job: tuple[RunConfig, str, GraspRect, str, int]) -> dict[str, Any]:
    """One refinement of ``(run settings at the budget wanted, object, start grasp, refiner, its place)``: the
    run's row of it (its ``wall_s`` the refinement's own) and ``setup_s``, the object's loading, settling and
    imaging, seconds; an error is recorded, not raised."""
    config, name, start, refiner, number = job
    record: dict[str, Any] = {"object": name, "refiner": refiner, "budget": config.budget}
    started = time.perf_counter()
    try:
        sim = make_engine(name, config.sim)
        setup_s = time.perf_counter() - started
        result = refine_start(sim, name, start, config, config.make_objective(), refiner, number)
    except Exception as error:  # one failure is recorded against its refinement; the others go on
        return record | {"error": f"{type(error).__name__}: {error}"}
    return record | dataclasses.asdict(RefinementRow.of(result)) | {"setup_s": setup_s}


def _missed(row: dict[str, Any]) -> str:
    """A refinement not verified: its object, with its verified robust success where it has one."""
    p = row.get("verify_p")
    return row["object"] if p is None else f"{row['object']} ({p:.2f})"


def _read_rows(rows_file: Path) -> list[dict[str, Any]]:
    """The rows written so far; a last line cut off by a kill is dropped."""
    if not rows_file.exists():
        return []
    rows = []
    for line in rows_file.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            print(f"{rows_file}: an incomplete line dropped", file=sys.stderr)
    return rows


def _claim_out(out: Path, run: Path, config: RunConfig, seed_as: str | None) -> None:
    """Record which run (and ``--seed-as``) ``out`` belongs to, or refuse an ``out`` that holds other rows."""
    settings = json.dumps(config.to_dict(), sort_keys=True)
    source = {"run": str(run.resolve()), "settings_digest": hashlib.sha256(settings.encode()).hexdigest()[:16]}
    if seed_as is not None:
        source["seed_as"] = seed_as
    claimed = out / "source.json"
    if claimed.exists() and json.loads(claimed.read_text()) != source:
        sys.exit(f"error: {out} holds the refinements of another run or --seed-as ({claimed}); use a new --out")
    out.mkdir(parents=True, exist_ok=True)
    claimed.write_text(json.dumps(source, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="finished run folder (read only)")
    parser.add_argument("--refiners", type=parse_refiner, nargs="+", required=True, help="NAME or NAME:BUDGET")
    parser.add_argument("--objects", nargs="*", help="only these of the run's refined objects")
    parser.add_argument("--workers", type=int, default=2, help="refinements run side by side (processes)")
    parser.add_argument(
        "--seed-as",
        metavar="NAME",
        help="seed every refiner as the run seeds NAME (e.g. a refiner the run did not use with the seed of the one "
        "that came first, as a new run listing it first would)",
    )
    parser.add_argument(
        "--learned-confirm",
        action=argparse.BooleanOptionalAction,
        help="the learned refiner's confirm (default: the run's)",
    )
    parser.add_argument(
        "--learned-centre",
        action=argparse.BooleanOptionalAction,
        help="the learned refiner's centre: the centre phase after its search (default: the run's)",
    )
    parser.add_argument("--check", action="store_true", help="require the run's rows where refiner and budget match")
    parser.add_argument("--out", type=Path, required=True, help="folder of rows.jsonl")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers {args.workers}: must be at least 1")

    with open_run(args.run) as run:
        config = run.config
        stored = {(r.object, r.refiner): r for r in run.store.read(RefinementRow)}
        raised = {(e.object, e.refiner) for e in run.store.read(RefinementErrorRow)}
    starts = {name: row.start for (name, _), row in stored.items()}  # one start per object, whichever refiner
    lost = sorted({name for name, _ in raised} - set(starts))
    if lost:
        print(f"left out: {', '.join(lost)} (every refiner raised in the run: no start grasp stored)", file=sys.stderr)
    objects = sorted(starts)
    if args.objects:
        unknown = sorted(set(args.objects) - set(objects))
        if unknown:
            parser.error(f"--objects {' '.join(unknown)}: no refinement of it stored in {args.run}")
        objects = sorted(set(args.objects))
    overrides = {
        key: value
        for key, value in (("confirm", args.learned_confirm), ("centre", args.learned_centre))
        if value is not None
    }
    if overrides:
        learned = dataclasses.replace(config.refiner_config("learned"), **overrides)
        config = dataclasses.replace(config, refiner_settings=config.refiner_settings | {"learned": learned})
    objective = config.make_objective()
    wanted = list(dict.fromkeys((refiner, budget or config.budget) for refiner, budget in args.refiners))
    settings = {}
    for refiner, budget in wanted:
        try:
            settings[budget] = dataclasses.replace(config, budget=budget)
        except ValueError as error:
            parser.error(f"--refiners {refiner}:{budget}: {error}")
    order = list(dict.fromkeys([*config.refiners, *(refiner for refiner, _ in wanted)]))
    if args.seed_as is not None and args.seed_as not in order:
        parser.error(f"--seed-as {args.seed_as}: neither a refiner of the run ({', '.join(config.refiners)}) nor given")

    def place(refiner: str) -> int:
        """The refiner's place in the run's list, which its seed is drawn for (``--seed-as``: that refiner's)."""
        return order.index(refiner if args.seed_as is None else args.seed_as) + 1

    _claim_out(args.out, args.run, config, args.seed_as)
    rows_file = args.out / "rows.jsonl"
    rows = [r for r in _read_rows(rows_file) if "error" not in r]
    done = {(r["object"], r["refiner"], r["budget"]) for r in rows}
    jobs = [
        (settings[budget], name, starts[name], refiner, place(refiner))
        for refiner, budget in wanted
        for name in objects
        if (name, refiner, budget) not in done
    ]
    print(f"{len(jobs)} refinements to make ({len(done)} already in {rows_file})", file=sys.stderr)
    errors = []
    with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool, rows_file.open("a") as out:
        for future in as_completed([pool.submit(_refine, job) for job in jobs]):
            line = json.dumps(future.result())
            record = json.loads(line)  # as a later call reads it back (tuples as lists)
            out.write(line + "\n")
            out.flush()
            (errors if "error" in record else rows).append(record)
            verdict = record.get("error") or f"verified {record['verified_success']}, {record['trials_used']} used"
            print(f"{record['object']} {record['refiner']}:{record['budget']}: {verdict}", file=sys.stderr)

    unit = objective.budget_unit
    print(f"Run {args.run}: {config.sim.world} world, {config.objective} objective, its budget {config.budget}.")
    print()
    print(
        f"| refiner | budget ({unit}) | rescued: verified / refined objects [95 % CI] | the run's own at its budget "
        f"{config.budget}, same objects | met the stop rule / refined | not verified (verified p) | median {unit} "
        f"used (search) | {unit} in all (search, centre, verification) | median wall per refinement (s) | raised |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    mismatches: list[str] = []
    compared = 0
    for refiner, budget in wanted:
        mine = [r for r in rows if r["refiner"] == refiner and r["budget"] == budget and r["object"] in objects]
        failed = [e for e in errors if e["refiner"] == refiner and e["budget"] == budget]
        total = len(mine) + len(failed)
        verified = sum(r["verified_success"] for r in mine)
        if refiner in config.refiners:
            own = [stored[(o, refiner)] for o in objects if (o, refiner) in stored]
            own_raised = sum((o, refiner) in raised for o in objects)
            own_text = rate(sum(r.verified_success for r in own), len(own) + own_raised)
        else:
            own_text = "– (not in the run)"
        used = statistics.median(r["trials_used"] for r in mine) if mine else "–"
        wall = f"{statistics.median(r['wall_s'] for r in mine):.1f}" if mine else "–"
        solved = f"{sum(r['solved'] for r in mine)}/{total}"
        missed = ", ".join(
            [*(_missed(r) for r in mine if not r["verified_success"]), *(f"{e['object']} (raised)" for e in failed)]
        )
        missed = missed or "–"
        # Under paper the verification is the N fresh trials (no verify_samples column); a refinement that raised
        # left no count.
        spent = sum(r["trials_used"] + r["centre_trials_used"] + (r["verify_samples"] or config.trials) for r in mine)
        print(
            f"| {refiner} | {budget} | {rate(verified, total)} | {own_text} | {solved} | {missed} | {used} | "
            f"{spent:,} | {wall} | {len(failed)} |"
        )
        if args.check and budget == config.budget and refiner in config.refiners:
            for r in mine:
                run_row = dataclasses.asdict(stored[(r["object"], refiner)])
                compared += 1
                if any(json.loads(json.dumps(v)) != r[k] for k, v in run_row.items() if k not in UNCHECKED):
                    mismatches.append(f"{r['object']} {refiner}")
            mismatches += [f"{e['object']} {refiner} (raised: {e['error']})" for e in failed]
    if args.check:
        print()
        if mismatches:
            sys.exit(f"check failed: {'; '.join(mismatches)}")
        if not compared:
            sys.exit("check failed: no refinement at the run's own budget by one of its refiners to compare")
        print(f"check: all {compared} refinements at the run's budget equal the run's rows (but for the wall time)")


if __name__ == "__main__":
    main()
