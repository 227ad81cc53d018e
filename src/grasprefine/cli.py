"""Command-line front end: ``grasprefine render | grasp | demo``.

Thin by design: it parses options, calls the library and prints. Library errors are reported as one line
naming the object and the problem, with exit status 2.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from grasprefine.types import GraspRect, GraspRefineError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="grasprefine: propose parallel-jaw grasps from an overhead image, test them in MuJoCo, refine failures.",
)

ObjectArg = Annotated[
    str,
    typer.Argument(
        metavar="OBJECT",
        help="Object: urdfs:N, box:LxWxH, cylinder:RxH (metres) or a path to an .obj/.stl/.ply mesh in metres.",
    ),
]
BackendOpt = Annotated[
    str,
    typer.Option("--camera-backend", help="Overhead rendering: auto, gl (MUJOCO_GL) or raycast (GL-free)."),
]
RobotOpt = Annotated[str, typer.Option("--robot", help="floating (gripper on servos) or ur5 (gripper on a UR5 arm).")]


def _fail(error: Exception) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def _simulator(spec: str, backend: str, robot: str = "floating"):
    from grasprefine.sim import CameraConfig, GraspSimulator, SimConfig

    try:
        return GraspSimulator(spec, SimConfig(camera=CameraConfig(backend=backend), robot=robot))
    except (GraspRefineError, ValueError) as error:
        _fail(error)


@app.command()
def render(
    obj: ObjectArg,
    out: Annotated[Path, typer.Option("--out", help="Folder to write the images into.")],
    camera_backend: BackendOpt = "auto",
) -> None:
    """Settle OBJECT on the table and write the overhead rgb.png, depth.npy, depth.png, mask.png, camera.json."""
    from grasprefine.outputs import write_overhead

    sim = _simulator(obj, camera_backend)
    paths = write_overhead(sim.image, out)
    typer.echo(
        f"{obj}: settled in {sim.settle.time_s:.2f} s, {int(sim.image.mask.sum())} object pixels "
        f"({sim.image.backend}); wrote {', '.join(p.name for p in paths.values())} to {out}"
    )


@app.command()
def grasp(
    obj: ObjectArg,
    rect: Annotated[
        tuple[float, float, float, float],
        typer.Option("--rect", help="Grasp rectangle X Y THETA W: centre pixel, closing axis (deg), opening (px)."),
    ],
    trials: Annotated[int, typer.Option(min=1, help="Number of seeded trials.")] = 3,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the trial perturbations.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    video: Annotated[Path | None, typer.Option(help="Write a side-view clip of trial 0 (e.g. grasp.mp4).")] = None,
    force: Annotated[bool, typer.Option(help="Try even if the object exceeds the gripper opening.")] = False,
    camera_backend: BackendOpt = "auto",
    robot: RobotOpt = "floating",
) -> None:
    """Run seeded grasp trials of one rectangle on OBJECT and report outcomes and scores."""
    from grasprefine.sim import ObjectExcludedError

    sim = _simulator(obj, camera_backend, robot)
    try:
        grasp_rect = GraspRect(*rect)
        result = sim.evaluate(grasp_rect, trials=trials, seed=seed, force=force)
    except ObjectExcludedError as excluded:
        payload = {
            "object": obj,
            "excluded": "exceeds gripper opening",
            "min_width_m": excluded.min_width_m,
            "max_opening_m": excluded.max_opening_m,
        }
        typer.echo(json.dumps(payload) if as_json else str(excluded))
        return
    except (GraspRefineError, ValueError) as error:
        _fail(error)
    if video is not None:
        sim.record_video(grasp_rect, str(video), seed=seed)
    payload = {"object": obj, **result.to_dict(), "seed": seed}
    if as_json:
        typer.echo(json.dumps(payload))
        return
    typer.echo(
        f"{obj} rect {grasp_rect.as_tuple()}: opening {result.world.opening * 1000:.1f} mm"
        + (" (clipped)" if result.world.clipped else "")
    )
    for index, trial in enumerate(result.trials):
        typer.echo(
            f"  trial {index}: {trial.outcome.value:15s} rotation {trial.rotation_deg:6.2f}°  "
            f"lift {trial.lift_m * 1000:6.1f} mm  score {trial.score:+.4f}"
            + (f"  sim error: {trial.sim_error}" if trial.sim_error else "")
        )
    typer.echo(
        f"  {'success' if result.success else 'failure'}, mean score {result.score:+.4f}"
        + (f"; video: {video}" if video else "")
    )


def _require_run(run_dir: Path) -> None:
    """Fail with a clear message unless ``run_dir`` holds a run's results database."""
    if not (run_dir / "results.sqlite").is_file():
        _fail(ValueError(f"{run_dir} holds no results.sqlite: not a run folder"))


def _slug(spec: str) -> str:
    """A folder name for an object: a mesh file's stem, or the specification with ':' replaced."""
    return Path(spec).stem if Path(spec).expanduser().is_file() else spec.replace(":", "_")


@app.command()
def label(
    obj: ObjectArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print the candidates as a JSON list.")] = False,
    out: Annotated[Path | None, typer.Option(help="Folder for overlay.png (default runs/label/OBJECT).")] = None,
    camera_backend: BackendOpt = "auto",
) -> None:
    """Propose geometric grasp candidates for OBJECT from its overhead image; draw them on overlay.png."""
    from grasprefine.evaluation import label_simulator_image
    from grasprefine.outputs import write_png
    from grasprefine.viz import draw_grasps

    sim = _simulator(obj, camera_backend)
    labels = label_simulator_image(sim)
    folder = out or Path("runs") / "label" / _slug(obj)
    folder.mkdir(parents=True, exist_ok=True)
    jaw = labels.jaw.pad_width_px if labels.jaw else 10.0
    write_png(folder / "overlay.png", draw_grasps(sim.image.rgb, [c.rect for c in labels.candidates], jaw))
    if as_json:
        typer.echo(json.dumps([c.to_dict() for c in labels.candidates]))
        return
    typer.echo(f"{obj}: {len(labels.candidates)} candidates" + (f" ({labels.reason})" if labels.reason else ""))
    for index, candidate in enumerate(labels.candidates):
        x, y, theta, w = candidate.rect.as_tuple()
        typer.echo(
            f"  {index:3d}: x {x:6.1f}  y {y:6.1f}  θ {theta:+6.1f}°  w {w:5.1f} px  "
            f"({candidate.keypoint_kind}, normal deviation {candidate.normal_deviation_deg:.1f}°)"
        )
    typer.echo(f"overlay: {folder / 'overlay.png'}")


@app.command()
def evaluate(
    obj: ObjectArg,
    trials: Annotated[int, typer.Option(min=1, help="Trials per candidate.")] = 3,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the trial perturbations.")] = 0,
    workers: Annotated[int | None, typer.Option(min=1, help="Threads for the trials (default: one per core).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[Path | None, typer.Option(help="Folder for overlay.png (default runs/evaluate/OBJECT).")] = None,
    camera_backend: BackendOpt = "auto",
) -> None:
    """Label OBJECT, try every candidate in simulation, and classify the object."""
    from grasprefine.evaluation import evaluate_object
    from grasprefine.outputs import write_png
    from grasprefine.sim import CameraConfig, SimConfig
    from grasprefine.viz import OUTCOME_COLOURS, draw_grasps

    config = SimConfig(camera=CameraConfig(backend=camera_backend))
    evaluation, sim, labels = evaluate_object(obj, trials=trials, seed=seed, workers=workers, sim_config=config)
    if sim is not None:
        folder = out or Path("runs") / "evaluate" / _slug(obj)
        folder.mkdir(parents=True, exist_ok=True)
        colours = [OUTCOME_COLOURS[min(r.trials, key=lambda t: t.score).outcome] for r in evaluation.results]
        jaw = labels.jaw.pad_width_px if labels is not None and labels.jaw else 10.0
        write_png(
            folder / "overlay.png", draw_grasps(sim.image.rgb, [c.rect for c in evaluation.candidates], jaw, colours)
        )
    if as_json:
        typer.echo(json.dumps(evaluation.to_dict()))
        return
    typer.echo(f"{obj}: {evaluation.object_class}" + (f" ({evaluation.reason})" if evaluation.reason else ""))
    for index, (candidate, result) in enumerate(zip(evaluation.candidates, evaluation.results, strict=True)):
        x, y, theta, w = candidate.rect.as_tuple()
        outcomes = ", ".join(t.outcome.value for t in result.trials)
        typer.echo(
            f"  {index:3d}: ({x:6.1f}, {y:6.1f}, {theta:+6.1f}°, {w:5.1f} px)  {outcomes:45s} "
            f"score {result.score:+.3f}{'  ✓' if result.success else ''}"
        )
    if sim is not None:
        typer.echo(f"overlay: {folder / 'overlay.png'}")
    if evaluation.object_class == "error":
        raise typer.Exit(code=2)


@app.command()
def refine(
    obj: ObjectArg,
    rect: Annotated[
        tuple[float, float, float, float],
        typer.Option("--rect", help="Start grasp X Y THETA W (pixels, degrees), usually a failed candidate."),
    ],
    refiner: Annotated[str, typer.Option(help="Refiner: dqn, hill, cem or random.")] = "dqn",
    budget: Annotated[int, typer.Option(min=1, help="Simulated trials allowed (cache hits are free).")] = 9000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the refiner's own randomness.")] = 0,
    trials: Annotated[int, typer.Option(min=1, help="Trials per grasp (N).")] = 3,
    trial_seed: Annotated[int, typer.Option(min=0, help="Seed of the trial perturbations.")] = 0,
    stop_score: Annotated[
        float, typer.Option(help="Stop at a grasp succeeding in all trials with this mean score.")
    ] = 0.95,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[
        Path | None, typer.Option(help="Folder for refinement.png (reward curve, start/middle/best).")
    ] = None,
    camera_backend: BackendOpt = "auto",
) -> None:
    """Refine a start grasp on OBJECT, then verify the best grasp with N fresh trials."""
    from grasprefine.agents import make_refiner, run_refiner
    from grasprefine.refinement import RefinementSession

    sim = _simulator(obj, camera_backend)
    try:
        start = GraspRect(*rect)
        session = RefinementSession(sim, start, trials=trials, seed=trial_seed, budget=budget, stop_score=stop_score)
        result = run_refiner(make_refiner(refiner), session, seed=seed)
    except (GraspRefineError, ValueError) as error:
        _fail(error)
    payload = result.to_dict()
    if out is not None:
        from grasprefine.plots import save_refinement_figure

        payload["figure"] = str(save_refinement_figure(result, sim, out / "refinement.png"))
    if as_json:
        typer.echo(json.dumps(payload))
        return
    typer.echo(f"{obj}: {refiner} from {start.as_tuple()} (score {result.start_result.score:+.3f})")
    typer.echo(
        f"  best {tuple(round(v, 2) for v in result.best.as_tuple())}: score {result.best_result.score:+.3f}, "
        f"verified {'success' if result.verified_success else 'failure'} "
        f"({', '.join(payload['verification_outcomes'])})"
    )
    typer.echo(
        f"  {result.trials_used} trials simulated, first success after {result.trials_to_first_success}, "
        f"{result.cache_hits}/{result.evaluations} evaluations from the cache, {result.wall_s:.1f} s"
    )
    if out is not None:
        typer.echo(f"  figure: {payload['figure']}")


@app.command()
def run(
    out: Annotated[Path, typer.Option("--out", help="Run folder: results.sqlite, config.json, report.md/.html.")],
    dataset: Annotated[str | None, typer.Option(help="urdfs, or a folder of .obj/.stl/.ply meshes (metres).")] = None,
    objects: Annotated[int | None, typer.Option(min=1, help="Objects sampled from the dataset [default: 300].")] = None,
    sample_seed: Annotated[int | None, typer.Option(min=0, help="Seed of the object sample [default: 0].")] = None,
    refiners: Annotated[
        str | None, typer.Option(help="Comma-separated refiners: dqn,cem,hill,random [default: dqn].")
    ] = None,
    refine: Annotated[str | None, typer.Option(help="Objects to refine: ungraspable (paper) or failed.")] = None,
    trials: Annotated[int | None, typer.Option(min=1, help="Trials per grasp [default: 3].")] = None,
    budget: Annotated[int | None, typer.Option(min=1, help="Simulated trials per refinement [default: 9000].")] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help="Seed of trials, candidate choice, refiners [default: 0].")
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of settings (command-line options win).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes [default: one per core].")] = None,
    executor: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")] = None,
    robot: Annotated[str | None, typer.Option(help="floating or ur5 [default: floating, or the config's].")] = None,
) -> None:
    """Run (or resume) the whole experiment: label, try, classify, refine, verify, store, report."""
    from grasprefine.pipeline import load_config, run_experiment

    if executor not in ("local", "ray"):
        _fail(ValueError(f"executor must be local or ray, got {executor!r}"))
    try:
        settings = load_config(
            config,
            dataset=dataset,
            objects=objects,
            sample_seed=sample_seed,
            refine=refine,
            trials=trials,
            budget=budget,
            seed=seed,
            refiners=None if refiners is None else tuple(r.strip() for r in refiners.split(",")),
        )
        if robot is not None:
            settings = dataclasses.replace(settings, sim=dataclasses.replace(settings.sim, robot=robot))
        results = run_experiment(
            settings, out, workers=workers, executor=executor, ray_address=ray_address, echo=typer.echo
        )
    except (GraspRefineError, ValueError, RuntimeError) as error:
        _fail(error)
    _print_summary(results, comparison=False)


def _print_summary(results: Path, comparison: bool) -> None:
    """Print a finished run's paper-style table (and the refiner comparison) and where its report is."""
    from grasprefine.report import RunSummary

    summary = RunSummary.read(results)
    typer.echo("\n" + summary.paper_table().markdown())
    if comparison:
        typer.echo("\n" + summary.comparison_table().markdown())
    typer.echo(f"\nreport: {results.parent / 'report.html'} (and report.md)")


@app.command()
def report(run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run.")]) -> None:
    """Write report.md and a self-contained report.html from a run's results database."""
    from grasprefine.report import write_report

    _require_run(run_dir)
    markdown, html = write_report(run_dir)
    typer.echo(f"report: {html} (and {markdown.name})")


@app.command()
def robustness(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run.")],
    samples: Annotated[int, typer.Option(min=1, help="Perturbed executions per grasp.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the perturbations.")] = 0,
) -> None:
    """Success probability of refined and best geometric grasps under larger perturbations; updates the report."""
    from grasprefine.report import write_report
    from grasprefine.robustness import run_robustness

    _require_run(run_dir)
    try:
        rows = run_robustness(run_dir, samples=samples, seed=seed)
    except (GraspRefineError, ValueError) as error:
        _fail(error)
    for row in rows:
        typer.echo(
            f"{row['object']} {row['grasp']:>16s}: {row['successes']}/{row['samples']} "
            f"({100 * row['probability']:.0f} %, 95 % CI {100 * row['low']:.0f}–{100 * row['high']:.0f} %)"
        )
    _, html = write_report(run_dir)
    typer.echo(f"report: {html}")


@app.command()
def transfer(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run.")],
    to: Annotated[
        str, typer.Option("--to", help="pybullet (second engine) or ur5 (MuJoCo, gripper on a UR5).")
    ] = "pybullet",
) -> None:
    """Re-run every refined grasp and failed start of a run in another model; report the agreement."""
    from grasprefine.report import write_report
    from grasprefine.transfer import agreement, run_transfer

    _require_run(run_dir)
    try:
        rows = run_transfer(run_dir, to)
    except (GraspRefineError, ValueError) as error:
        _fail(error)
    for key, (agree, total) in agreement(rows).items():
        typer.echo(f"{key.replace('_', ' ')}: {agree}/{total}")
    _, html = write_report(run_dir)
    typer.echo(f"report: {html}")


@app.command()
def export(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run.")],
    frame: Annotated[str, typer.Option(help="world, or robot (the UR5's base frame, with IK joints).")] = "world",
    out: Annotated[Path | None, typer.Option(help="JSON file to write (default RUN_DIR/grasps_FRAME.json).")] = None,
) -> None:
    """Write the run's refined grasps as poses (position, quaternion, opening in metres) in JSON."""
    from grasprefine.export import export_grasps

    _require_run(run_dir)
    try:
        entries = export_grasps(run_dir, frame)
    except (GraspRefineError, ValueError) as error:
        _fail(error)
    path = out or run_dir / f"grasps_{frame}.json"
    path.write_text(json.dumps(entries, indent=2) + "\n")
    typer.echo(f"{len(entries)} grasps in the {frame} frame: {path}")


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Run folder of the demo.")] = Path("runs/demo"),
    objects: Annotated[int, typer.Option(min=1, help="urdfs objects.")] = 12,
    budget: Annotated[int, typer.Option(min=3, help="Simulated trials per refinement.")] = 300,
) -> None:
    """A small run on built-in objects: 12 urdfs objects, every refiner on a failed candidate, reduced budget."""
    from grasprefine.pipeline import RunConfig, run_experiment

    settings = RunConfig(objects=objects, refiners=("dqn", "cem", "hill", "random"), refine="failed", budget=budget)
    _print_summary(run_experiment(settings, out, echo=typer.echo), comparison=True)


def main() -> None:
    """Entry point for ``python -m grasprefine``."""
    app(prog_name="grasprefine")


if __name__ == "__main__":
    sys.exit(main())
