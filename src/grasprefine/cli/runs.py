"""Commands on a whole run: ``run`` (the experiment), ``demo`` (a small one) and ``report``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any

import typer

from grasprefine.agents import REFINERS
from grasprefine.cli.common import (
    BUDGET_DEFAULTS,
    DEFAULTS,
    ENGINE_CHOICES,
    GRIPPER_CHOICES,
    OBJECTIVE_CHOICES,
    REFINER_DEFAULTS,
    WORLD_OBJECTIVES,
    JsonOpt,
    ObjectiveOpt,
    RunDirArg,
    WorldOpt,
    as_option,
    checked_engine,
    checked_objective,
    checked_robot,
    checked_world,
    choices,
    command,
    emit,
    fail,
    gripper_config,
    names_of,
    sim_config,
    with_grip_force,
    world_objective,
)
from grasprefine.pipeline import RefineMode, RunConfig
from grasprefine.pipeline.demo import DEMO_SIZES, demo_config
from grasprefine.pipeline.executors import EXECUTORS
from grasprefine.robots import ROBOTS
from grasprefine.sim.worlds import COMMAND_WORLD, WORLDS


def setting(kind: type, help_text: str, default: Any, **option: Any) -> Any:
    """The type of an optional ``run`` option for a run setting: unset (None) unless given, so that the TOML file
    and then the defaults decide; its help ends with the default."""
    return Annotated[kind | None, typer.Option(help=f"{help_text} (default: {default}).", **option)]


@command
def run(
    out: Annotated[Path, typer.Option("--out", help="Run folder: results.sqlite, config.json, report.md/.html.")],
    dataset: setting(str, "urdfs, a folder of URDF objects or of .obj/.stl/.ply meshes", DEFAULTS.dataset) = None,
    objects: setting(int, "Objects sampled from the dataset", DEFAULTS.objects, min=1) = None,
    sample_seed: setting(int, "Seed of the object sample", DEFAULTS.sample_seed, min=0) = None,
    refiners: setting(str, f"Comma-separated refiners of {names_of(REFINERS)}", REFINER_DEFAULTS) = None,
    refine: setting(
        str, f"Objects to refine: {', '.join(RefineMode)} ({RefineMode.UNGRASPABLE} is the paper's)", DEFAULTS.refine
    ) = None,
    judge_every_candidate: Annotated[
        bool | None,
        typer.Option(
            "--judge-every-candidate/--judge-until-success",
            help="Under the robust objective, estimate every candidate, or (the default) only those the run "
            "needs: an object's candidates until one succeeds (with --refine failed, in a seeded random order until "
            "one has succeeded and one failed, the first failure the start). The same classes either way.",
        ),
    ] = None,
    trials: setting(
        int,
        "Trials per grasp (candidates; under the paper objective also refinement and verification)",
        DEFAULTS.trials,
        min=1,
    ) = None,
    budget: setting(int, "Simulated trials (robust: samples) per refinement", BUDGET_DEFAULTS, min=1) = None,
    seed: setting(int, "Seed of the trial perturbations, candidate choice and refiners", DEFAULTS.seed, min=0) = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of settings (command-line options win).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes [default: one per core].")] = None,
    executor: Annotated[str, typer.Option(help=choices(EXECUTORS))] = next(iter(EXECUTORS)),
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")] = None,
    robot: setting(str, f"Gripper mounting: {', '.join(ROBOTS)}", DEFAULTS.sim.robot) = None,
    world: setting(str, f"Simulation world: {names_of(WORLDS)}", COMMAND_WORLD) = None,
    engine: setting(str, f"Physics engine of the trials: {ENGINE_CHOICES[:-1]}", DEFAULTS.sim.engine) = None,
    gripper: setting(
        str,
        f"Gripper, with its datasheet settings (\\[sim.gripper]): {GRIPPER_CHOICES[:-1]}",
        DEFAULTS.sim.gripper.model,
    ) = None,
    grip_force: setting(
        float, "Squeeze of each finger, newtons, within the gripper's datasheet range", "the gripper's"
    ) = None,
    objective: setting(
        str, f"What makes a grasp successful: {OBJECTIVE_CHOICES[:-1]}", f"the world's: {WORLD_OBJECTIVES}"
    ) = None,
    fallback: Annotated[
        bool | None,
        typer.Option(
            "--fallback/--no-fallback",
            help="Fallback candidates where the published checks leave none (\\[labeler] fallback; default: off).",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Run (or resume) the whole experiment: label, try, classify, refine, verify, store, report."""
    from grasprefine.pipeline import command_config

    if executor not in EXECUTORS:
        fail(f"--executor {executor!r}: choose one of {names_of(EXECUTORS)}")
    if config is not None and not config.is_file():
        fail(f"--config {config}: no such file")
    if objective is not None:
        checked_objective(objective)
    if world is not None:
        checked_world(world)
    try:
        settings = command_config(
            config,
            world,
            dataset=dataset,
            objects=objects,
            sample_seed=sample_seed,
            refine=refine,
            judge_every_candidate=judge_every_candidate,
            trials=trials,
            budget=budget,
            seed=seed,
            objective=objective,
            refiners=None if refiners is None else tuple(r.strip() for r in refiners.split(",")),
        )
    except ValueError as error:  # a --budget too small for the objective, an unknown --refine …: named as the option
        fail(as_option(error, {"budget": budget, "refiners": refiners, "refine": refine}))
    if engine is not None:
        checked_engine(engine)
    if robot is not None:
        checked_robot(robot)
    overrides = {k: v for k, v in (("robot", robot), ("engine", engine)) if v is not None}
    if gripper is not None:  # the gripper's datasheet settings, in place of the file's [sim.gripper]
        overrides["gripper"] = gripper_config(gripper, grip_force)
        overrides["mount"] = dataclasses.replace(settings.sim.mount, tcp_offset=overrides["gripper"].hand_length)
    elif grip_force is not None:  # the file's gripper (or the default), squeezing harder or softer
        overrides["gripper"] = with_grip_force(settings.sim.gripper, grip_force)
    if overrides:
        settings = dataclasses.replace(settings, sim=dataclasses.replace(settings.sim, **overrides))
    if fallback is not None:
        settings = dataclasses.replace(settings, labeler=dataclasses.replace(settings.labeler, fallback=fallback))
    _run_and_report(
        settings, out, as_json, comparison=False, workers=workers, executor=executor, ray_address=ray_address
    )


def _by_objective(figure: Any) -> str:
    """One figure of the demo's size under each objective, for a help text."""
    return ", ".join(f"{figure(size)} under {objective}" for objective, size in DEMO_SIZES.items())


@command
def demo(
    out: Annotated[Path, typer.Option("--out", help="Run folder of the demo.")] = Path("runs/demo"),
    objects: Annotated[
        int | None,
        typer.Option(min=1, help=f"urdfs objects (default: {_by_objective(lambda size: size.objects)})."),
    ] = None,
    budget: Annotated[
        int | None,
        typer.Option(
            min=3,
            help="Simulated trials per refinement, at least 100 under robust "
            f"(default: {_by_objective(lambda size: size.budget)}).",
        ),
    ] = None,
    world: WorldOpt = COMMAND_WORLD,
    objective: ObjectiveOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """A small run on built-in objects: the refiners on a failed candidate of each object, reduced budgets, sized by
    the objective (robust, the realistic world's: 3 objects, no centre phase, ≈ 1 min on 2 cores)."""
    if out.exists() and not out.is_dir():
        fail(f"--out {out}: exists and is not a folder")
    try:
        settings = demo_config(world_objective(objective, checked_world(world)), objects=objects, budget=budget)
    except ValueError as error:  # a --budget too small for the objective, named as the option
        fail(as_option(error, {"budget": budget}))
    settings = dataclasses.replace(settings, sim=sim_config(settings.sim.camera.backend, world))
    _run_and_report(settings, out, as_json, comparison=True)


def _run_and_report(settings: RunConfig, out: Path, as_json: bool, *, comparison: bool, **executor: Any) -> None:
    """Run (or resume) the experiment into ``out`` (a line per finished object, unless printing JSON), write its
    report, and print the run's tables (with ``comparison``, also the refiners side by side) and where its report
    is; exit 1 if objects or refinements errored. ``executor``: the workers, executor and Ray address."""
    from grasprefine.pipeline import RunErrors, open_run, run_experiment
    from grasprefine.pipeline.folder import RESULTS_FILE
    from grasprefine.report import RunSummary, write_report

    run_experiment(settings, out, echo=(lambda _: None) if as_json else typer.echo, **executor)
    markdown, html = write_report(out)
    with open_run(out) as opened:
        summary = RunSummary.load(opened)
        errors = RunErrors.of(opened.store)
    payload = {
        "results": str(out / RESULTS_FILE),
        "report": str(html),
        "errors": errors.to_dict(),
        "tables": summary.to_dict(),
    }

    def lines() -> list[str]:
        text = ["", summary.headline(), "", summary.objects_table().markdown(), "", summary.denominator_note()]
        text += ["", summary.rescue_table().markdown()]
        if comparison:
            text += ["", summary.comparison_table().markdown()]
        text += ["", f"report: {html} (and {markdown.name})", f"errors: {errors}"]
        return text

    emit(as_json, payload, lines)
    if errors:
        raise typer.Exit(code=1)


@command
def report(
    run_dir: RunDirArg,
    compare: Annotated[
        list[Path] | None,
        typer.Option(
            "--compare",
            metavar="OTHER_RUN",
            help="Another run (e.g. of the other objective) to set beside this one, per refiner; repeatable.",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Write report.md and a self-contained report.html from a run's results database (with --compare, a section
    setting other runs' robust success and transfer rates beside this run's)."""
    from grasprefine.report import write_report

    markdown, html = write_report(run_dir, compare or ())
    emit(as_json, {"markdown": str(markdown), "html": str(html)}, lambda: [f"report: {html} (and {markdown.name})"])
