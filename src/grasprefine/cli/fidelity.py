"""Commands that check a finished run's grasps beyond its own trials: ``robustness`` (larger perturbations),
``transfer`` (another simulator or the arm), ``export`` (poses for a robot)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from grasprefine.cli.common import JsonOpt, RunDirArg, choices, command, emit
from grasprefine.fidelity.export import FRAMES
from grasprefine.fidelity.transfer import TARGETS


@command
def robustness(
    run_dir: RunDirArg,
    samples: Annotated[int, typer.Option(min=1, help="Perturbed executions per grasp.")] = 20,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the robustness perturbations.")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Robust success of the start, best geometric and refined grasps of every refined object under larger
    perturbations, with 95 % intervals; updates the report."""
    from grasprefine.fidelity.robustness import record, run_robustness, summary
    from grasprefine.pipeline import open_run
    from grasprefine.report import write_report

    rows = run_robustness(run_dir, samples=samples, seed=seed)
    with open_run(run_dir) as run:
        refiners, objective = list(run.config.refiners), run.config.objective
    _, html = write_report(run_dir)
    payload = {"records": [record(r) for r in rows], "summary": summary(rows, refiners, objective), "report": str(html)}
    emit(
        as_json,
        payload,
        lambda: (
            [f"objective {objective}, {samples} perturbed executions per grasp, seed {seed}"]
            + [
                f"{r.object} {r.grasp:>16s}: {r.successes}/{r.samples} "
                f"({100 * r.p:.0f} %, 95 % CI {100 * r.ci_low:.0f}–{100 * r.ci_high:.0f} %)"
                for r in rows
            ]
            + [f"report: {html}"]
        ),
    )


@command
def transfer(
    run_dir: RunDirArg,
    to: Annotated[str, typer.Option("--to", help=choices(TARGETS))] = next(iter(TARGETS)),
    as_json: JsonOpt = False,
) -> None:
    """Re-run every refined grasp and failed start of a run in another model; report the transfer rate of the
    verified refined grasps per refiner."""
    from grasprefine.fidelity.transfer import TransferRate, records, run_transfer, summary
    from grasprefine.pipeline import open_run
    from grasprefine.report import write_report

    check = run_transfer(run_dir, to)
    with open_run(run_dir) as run:
        refiners = list(run.config.refiners)
    _, html = write_report(run_dir)
    payload = {
        "engine": to,
        "records": records(check.rows),
        "summary": summary(check, refiners),
        "report": str(html),
    }

    def line(name: str, rate: TransferRate) -> str:
        low, high = rate.ci
        held = f"{rate.held}/{rate.verified} verified refined grasps hold in {to}"
        if rate.verified:
            held += f" ({100 * rate.held / rate.verified:.0f} %, 95 % CI {100 * low:.0f}–{100 * high:.0f} %)"
        return (
            f"{name}: {held}; {rate.unverified_held}/{rate.unverified} unverified ones hold; "
            f"{rate.starts_failing}/{rate.starts} failed starts still fail"
        )

    emit(
        as_json,
        payload,
        lambda: (
            [f"objective {check.objective}"]
            + [line(name, TransferRate.of([r for r in check.rows if r.refiner == name])) for name in refiners]
            + [line("all refiners", TransferRate.of(check.rows)), f"report: {html}"]
        ),
    )


@command
def export(
    run_dir: RunDirArg,
    frame: Annotated[str, typer.Option(help=choices(FRAMES))] = next(iter(FRAMES)),
    out: Annotated[Path | None, typer.Option(help="Folder for grasps_FRAME.json (default RUN_DIR).")] = None,
    include_unverified: Annotated[
        bool,
        typer.Option(
            "--include-unverified",
            help="Also the refinements without a verified success (each marked verified_success: false).",
        ),
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Write the run's refined grasps with a verified success as poses (position, quaternion, opening in metres)
    to grasps_FRAME.json: the ones to take to an arm."""
    from grasprefine.fidelity.export import export_grasps

    every = export_grasps(run_dir, frame)
    entries = every if include_unverified else [entry for entry in every if entry["verified_success"]]
    unverified = sum(not entry["verified_success"] for entry in every)
    folder = out or run_dir
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"grasps_{frame}.json"
    path.write_text(json.dumps(entries, indent=2) + "\n")
    left_out = len(every) - len(entries)
    payload = {"frame": frame, "grasps": len(entries), "unverified": unverified, "left_out": left_out}

    def lines() -> list[str]:
        if include_unverified:
            return [f"{len(entries)} grasp(s) in the {frame} frame ({unverified} without a verified success): {path}"]
        kept = f"{len(entries)} grasp(s) with a verified success in the {frame} frame: {path}"
        dropped = f"{left_out} refinement(s) without a verified success left out (--include-unverified keeps them)"
        return [kept] + ([dropped] if left_out else [])

    emit(as_json, payload | {"path": str(path)}, lines)
