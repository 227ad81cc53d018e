"""Refiners on failed start grasps of unseen objects, in a world of choice under the robust objective.

    python benchmarks/robust_refinement.py --world realistic --urdfs 800 812 --kit DEXNET_KIT --kit-count 4 \\
        --refiners learned:300 cem:1000 --workers 2 --out out/robust-refinement

Start grasps: every test object (``urdfs`` FIRST…STOP−1 and, with ``--kit``, the ``--kit-count`` smallest
Dex-Net KIT meshes; none is in a learned model's training or validation split) is labelled in ``--world`` and
every candidate judged by the robust objective's sequential estimate (seed 0); from each object with a failed
candidate, one is drawn at random (seeded by the object's position in the list). Each object's is kept in
``OUT/starts-WORLD.json`` with its seed and the world's settings digest, and reused by a later run where both
are the same.

Refinements: each refiner refines each start once, in a fresh session (its own cache and ``--threads``
simulator threads, 1 by default; ``--workers`` refinements side by side; ``--workers 1 --threads 2`` times one
refinement on two cores, as ``grasprefine refine`` runs it) with the budget after its colon (samples, cache
hits free), the objective's early stop, centre phase (``--centre-budget``; it follows the learned refiner's
search only with ``--learned-centre``) and confirmation on fresh samples of a search's robust success and of the
centre phase's last grasp (``--no-confirm`` turns it off; the learned refiner's search asks for none unless
``--learned-confirm``). Its final grasp is then verified on the
objective's fresh samples (50, p ≥ 0.9 by default; never used by a search). Samples are the start's estimate,
the search's and the centre phase's; the wall time is the refinement's (search and centre), without the
verification. With ``--transfer ENGINE`` the refined grasp is also executed in that model (``pybullet``: the
floating gripper in PyBullet; ``ur5``: MuJoCo on the arm) with the N = 3 seeded trials of ``grasprefine
transfer`` (a run's default), mapped from the MuJoCo view; it *holds* there when all 3 succeed. Every row
(with its refined grasp) is appended to ``OUT/rows.jsonl`` as it finishes, with the settings digest, the
centre budget, the threads, the confirmation, the learned refiner's ``--learned-fallback``,
``--learned-confirm`` and ``--learned-centre`` and (the learned refiner's and the cross-object DQN's) the
digest of its model file, so an interrupted run resumes where it stopped and never mixes other settings in.

Prints one Markdown row per refiner: refinements, searches that met the stop rule, verified robust successes
(with the Wilson interval), the median samples to a verified success (a refinement that does not verify
counts as censored: larger than any), the median samples of all refinements, the median wall time, and with
``--transfer`` the verified refined grasps that hold in the other model.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from learned_vs_search import median_censored, unseen_objects

from grasprefine.agents import make_refiner, parse_refiner_budget, run_refiner
from grasprefine.agents.learned import LearnedConfig
from grasprefine.datasets import sha256
from grasprefine.evaluation import evaluate_object
from grasprefine.fidelity.transfer import TARGETS, seeded_trials, target_engine
from grasprefine.objectives import make_objective
from grasprefine.objectives.robust import RobustConfig
from grasprefine.refinement import RefinementSession
from grasprefine.sim import GraspSimulator, SimConfig
from grasprefine.sim.trial import TRIALS
from grasprefine.stats import wilson_interval
from grasprefine.types import GraspRect

VARIANT_DEFAULTS = {
    "threads": 1,
    "learned_fallback": None,
    "confirm": True,
    "learned_confirm": True,
    "learned_centre": True,
}
"""What a row written before an option existed was made with (before ``LearnedConfig.confirm`` and
``LearnedConfig.centre``, the learned refiner's search confirmed its successes and was centred)."""
LEARNED_OPTIONS = ("learned_fallback", "learned_confirm", "learned_centre")
"""The learned refiner's own options among a run's settings."""


def variant_of(refiner: str, variant: dict) -> dict:
    """What of a run's settings a refiner's rows depend on: all but the learned refiner's own options for others;
    for the learned refiner the centre budget only where the centre phase follows its search (else 0 and
    ``learned_centre`` off: rows made either way are the same)."""
    if refiner != "learned":
        return {k: v for k, v in variant.items() if k not in LEARNED_OPTIONS}
    if variant["learned_centre"] and variant["centre_budget"] > 0:
        return variant
    return variant | {"learned_centre": False, "centre_budget": 0}


@dataclasses.dataclass(frozen=True)
class Settings:
    """What every process needs to rebuild the world and the objective."""

    world: str
    centre_budget: int
    model: str | None
    threads: int
    learned_fallback: int | None
    confirm: bool = True
    learned_confirm: bool = False
    learned_centre: bool = False
    transfer: str | None = None

    @property
    def sim_config(self) -> SimConfig:
        return SimConfig(world=self.world)

    def objective(self):
        return make_objective("robust", RobustConfig(centre_budget=self.centre_budget, confirm=self.confirm))


def model_digests(path: str | None, world: str) -> dict[str, str]:
    """By refiner, the first 16 hex digits of the SHA-256 of its model file: the learned refiner's (``path``,
    else the one shipped for ``world`` and the robust objective, else the paper world's it falls back to) and
    the cross-object DQN's (the one shipped for ``world``, else the realistic world's), where it ships."""
    from grasprefine.agents.cross_dqn import FALLBACK_WORLD
    from grasprefine.agents.q_model import shipped_q_model_path
    from grasprefine.learning.model import default_model_path, shipped_model_path

    files = {
        "learned": Path(path) if path else shipped_model_path(world, "robust") or default_model_path(),
        "cross-dqn": shipped_q_model_path(world) or shipped_q_model_path(FALLBACK_WORLD),
    }
    return {name: sha256(file)[:16] for name, file in files.items() if file}


def failed_start(job: tuple[str, int, Settings]) -> dict:
    """One failed candidate of an object, drawn at random, with the object's counts."""
    spec, seed, settings = job
    started = time.perf_counter()
    evaluation, sim, _ = evaluate_object(
        spec, seed=0, workers=1, sim_config=settings.sim_config, objective=settings.objective()
    )
    if sim is not None:
        sim.close()
    judged = evaluation.judgements or evaluation.results
    failed = [c.rect.as_tuple() for c, j in zip(evaluation.candidates, judged, strict=True) if not j.success]
    start = failed[int(np.random.default_rng(seed).integers(len(failed)))] if failed else None
    return {
        "object": spec,
        "class": str(evaluation.object_class),
        "candidates": len(evaluation.candidates),
        "failed": len(failed),
        "start": start,
        "seconds": time.perf_counter() - started,
    }


def transfer_trials(sim: GraspSimulator, rect: GraspRect, settings: Settings) -> dict:
    """``rect`` executed in ``settings.transfer`` with the run's seeded trials: successes and whether it holds."""
    assert settings.transfer is not None
    other = target_engine(sim.name, settings.transfer, settings.sim_config)
    try:
        results = seeded_trials(other, sim.to_world(rect), 0, TRIALS)
    finally:
        other.close()
    successes = sum(r.success for r in results)
    return {
        "engine": settings.transfer,
        "trials": TRIALS,
        "successes": successes,
        "holds": successes == TRIALS,
    }


def refine(job: tuple[str, tuple[float, float, float, float], str, int, Settings]) -> dict:
    """One refiner on one start grasp, then its verification (and, with a transfer model, its trials there)."""
    spec, rect, name, budget, settings = job
    sim = GraspSimulator(spec, settings.sim_config)
    objective = settings.objective()
    session = RefinementSession(
        sim, GraspRect(*rect), objective=objective, seed=0, budget=budget, workers=settings.threads
    )
    config = (
        LearnedConfig(
            model_path=settings.model,
            fallback_after=settings.learned_fallback,
            confirm=settings.learned_confirm,
            centre=settings.learned_centre,
        )
        if name == "learned"
        else None
    )
    started = time.perf_counter()
    result = run_refiner(make_refiner(name, config), session, seed=0, verify=False)
    wall = time.perf_counter() - started
    verification = objective.verify(session.context, result.best, session.cache)
    transfer = transfer_trials(sim, result.best, settings) if settings.transfer else None
    sim.close()
    return {
        "object": spec,
        "start": rect,
        "refiner": name,
        "budget": budget,
        "solved": result.solved,
        "search_samples": result.trials_used,
        "centre_samples": result.centre_trials_used,
        "first_success_samples": result.trials_to_first_success,
        "verified": verification.success,
        "verified_p": verification.p,
        "refined": list(result.best.as_tuple()),
        "wall_s": wall,
    } | ({"transfer": transfer} if transfer else {})


def table(rows: list[dict], refiners: list[tuple[str, int]], transfer: str | None = None) -> list[str]:
    """The Markdown rows of :func:`main`'s table (with ``transfer``, a column of its verified grasps that hold
    in that model)."""
    held_column = f" verified refined grasps that hold in {transfer} (3 trials) [95 % CI] |" if transfer else ""
    lines = [
        "| refiner | budget (samples) | refinements | met the stop rule | verified robust success [95 % CI] | "
        "median samples spent by a refinement ending verified (start + search + centre; unverified = censored) | "
        "median samples, all | "
        f"median wall (s) |{held_column}",
        "|---|---|---|---|---|---|---|---|" + "---|" * bool(transfer),
    ]
    for name, budget in refiners:
        mine = [r for r in rows if r["refiner"] == name and r["budget"] == budget]
        if not mine:
            continue
        n, verified = len(mine), sum(r["verified"] for r in mine)
        low, high = wilson_interval(verified, n)
        used = [r["search_samples"] + r["centre_samples"] for r in mine]
        to_verified = [u if r["verified"] else None for u, r in zip(used, mine, strict=True)]
        held = ""
        if transfer:
            holds = sum(r["transfer"]["holds"] for r in mine if r["verified"])
            held_low, held_high = wilson_interval(holds, verified)
            held = f" {holds}/{verified} [{100 * held_low:.0f}, {100 * held_high:.0f}] |"
        lines.append(
            f"| {name} | {budget} | {n} | {sum(r['solved'] for r in mine)} | {verified}/{n} = "
            f"{100 * verified / n:.0f} % [{100 * low:.0f}, {100 * high:.0f}] | {median_censored(to_verified)} | "
            f"{statistics.median(used):g} | {statistics.median(r['wall_s'] for r in mine):.1f} |{held}"
        )
    return lines


def _refiner_budget(text: str) -> tuple[str, int]:
    try:
        name, budget = parse_refiner_budget(text, budget_required=True)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    assert budget is not None  # required above
    return name, budget


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--world", default="realistic", help="physics world of every simulation")
    parser.add_argument("--urdfs", type=int, nargs=2, default=(800, 812), metavar=("FIRST", "STOP"))
    parser.add_argument("--kit", type=Path, default=None, help="folder of the Dex-Net KIT .obj meshes")
    parser.add_argument("--kit-count", type=int, default=4, help="the smallest this many KIT meshes")
    parser.add_argument("--refiners", type=_refiner_budget, nargs="+", default=[("learned", 300), ("cem", 1000)])
    parser.add_argument("--centre-budget", type=int, default=RobustConfig().centre_budget)
    parser.add_argument("--model", default=None, help="the learned refiner's model (default: the shipped one)")
    parser.add_argument(
        "--learned-fallback",
        type=int,
        default=None,
        metavar="SAMPLES",
        help="the learned refiner's fallback_after: CEM takes over after this many samples (default: none)",
    )
    parser.add_argument(
        "--no-confirm",
        action="store_true",
        help="the objective's confirm off: a search's robust success is not estimated again on fresh samples",
    )
    parser.add_argument(
        "--learned-confirm",
        action="store_true",
        help="the learned refiner's search asks for the confirmation too (its confirm, off by default)",
    )
    parser.add_argument(
        "--learned-centre",
        action="store_true",
        help="the centre phase follows the learned refiner's search too (its centre, off by default)",
    )
    parser.add_argument(
        "--transfer",
        choices=sorted(TARGETS),
        default=None,
        help="also execute each refined grasp in this model with 3 seeded trials (as grasprefine transfer)",
    )
    parser.add_argument("--workers", type=int, default=2, help="refinements run side by side (processes)")
    parser.add_argument("--threads", type=int, default=1, help="simulator threads of each refinement")
    parser.add_argument("--out", type=Path, required=True, help="folder of starts-WORLD.json and rows.jsonl")
    args = parser.parse_args()
    objects = unseen_objects(args.urdfs, args.kit, args.kit_count)
    if args.workers < 1 or args.threads < 1:
        parser.error("--workers and --threads must be at least 1")
    if args.learned_fallback is not None and args.learned_fallback < 1:
        parser.error(f"--learned-fallback {args.learned_fallback}: must be a positive sample count")
    settings = Settings(
        args.world,
        args.centre_budget,
        args.model,
        args.threads,
        args.learned_fallback,
        not args.no_confirm,
        args.learned_confirm,
        args.learned_centre,
        args.transfer,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    context = multiprocessing.get_context("spawn")  # this process may hold a GL context: no fork
    with ProcessPoolExecutor(args.workers, mp_context=context) as pool:
        starts_path = args.out / f"starts-{args.world}.json"
        stored = json.loads(starts_path.read_text()) if starts_path.exists() else {}
        digest = settings.sim_config.digest
        jobs = [
            (spec, i, settings)
            for i, spec in enumerate(objects)
            if stored.get(spec, {}).get("draw") != {"seed": i, "settings_digest": digest}
        ]
        for (_, i, _), found in zip(jobs, pool.map(failed_start, jobs), strict=True):
            stored[found["object"]] = found | {"draw": {"seed": i, "settings_digest": digest}}
            starts_path.write_text(json.dumps(stored, indent=1))
        counts = [stored[spec] for spec in objects]
        starts = [(s["object"], tuple(s["start"])) for s in counts if s["start"] is not None]
        collected = time.perf_counter() - started
        rows_path = args.out / "rows.jsonl"
        done = [json.loads(line) for line in rows_path.read_text().splitlines()] if rows_path.exists() else []
        variant = {
            "settings_digest": digest,
            "centre_budget": args.centre_budget,
            "threads": args.threads,
            "learned_fallback": args.learned_fallback,
            "confirm": not args.no_confirm,
            "learned_confirm": args.learned_confirm,
            "learned_centre": args.learned_centre,
        }
        models = model_digests(args.model, args.world)
        done = [
            r
            for r in done
            if variant_of(r["refiner"], VARIANT_DEFAULTS | r["variant"]) == variant_of(r["refiner"], variant)
            and (r["object"], tuple(r["start"])) in starts
            and r.get("model") == models.get(r["refiner"])
            and (args.transfer is None or r.get("transfer", {}).get("engine") == args.transfer)
        ]
        # One row per refinement: a start made again for its transfer trials keeps only its latest row.
        done = list({(r["object"], tuple(r["start"]), r["refiner"], r["budget"]): r for r in done}.values())
        finished = {(r["object"], r["refiner"], r["budget"]) for r in done}
        jobs = [
            (spec, rect, name, budget, settings)
            for spec, rect in starts
            for name, budget in args.refiners
            if (spec, name, budget) not in finished
        ]
        with rows_path.open("a") as out:
            for row in pool.map(refine, jobs):
                row["variant"] = variant_of(row["refiner"], variant)
                row["model"] = models.get(row["refiner"])
                out.write(json.dumps(row) + "\n")
                out.flush()
                done.append(row)
    print(
        f"{len(objects)} test objects in the {args.world} world (robust objective): "
        f"{sum(s['candidates'] > 0 for s in counts)} with candidates, {len(starts)} with a failed one "
        f"(collected in {collected:.0f} s); centre budget {args.centre_budget} "
        f"(after the learned refiner's search: {'on' if args.learned_centre and args.centre_budget else 'off'}); "
        f"confirmation {'on' if settings.confirm else 'off'} "
        f"(the learned refiner's search: {'on' if settings.confirm and settings.learned_confirm else 'off'}); "
        f"total {time.perf_counter() - started:.0f} s with {args.workers} processes of {args.threads} simulator "
        f"thread{'s' * (args.threads != 1)}"
    )
    print("\n".join(table(done, args.refiners, args.transfer)))


if __name__ == "__main__":
    main()
