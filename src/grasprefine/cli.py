"""Command-line front end: ``grasprefine render | grasp | label | evaluate | refine | run | report | robustness |
transfer | export | demo | dataset | train``.

Thin by design: it parses options, calls the library and prints. Every flag name has one meaning across
commands:

* ``--out``: the folder a command writes into (never a file);
* ``--seed``: the seed of the trial perturbations (in ``run``/``demo`` the run's seed, which is also the trial
  seed; in ``robustness`` the seed of its larger perturbations); ``--refiner-seed``: a refiner's own randomness;
* ``--workers``: worker processes; ``--threads``: threads inside this process;
* ``--json``: print one JSON object (the keys are listed in the README) instead of text.

Bad input (a missing file or folder, an unusable object, a wrong option value) ends every command alike: one
line ``error: …`` on stderr naming the input and the problem, exit status 2. ``run`` and ``demo`` exit with
status 1 when the run finished but objects or refinements errored (the final line says how many).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from grasprefine.agents import REFINERS
from grasprefine.datasets import DATASETS
from grasprefine.fidelity.export import FRAMES
from grasprefine.fidelity.transfer import TARGETS
from grasprefine.labeling import LabelerConfig
from grasprefine.learning.dataset import DatasetConfig
from grasprefine.learning.training import TrainConfig
from grasprefine.objects.urdfs import URDF_COUNT
from grasprefine.pipeline import RefineMode, RunConfig
from grasprefine.pipeline.executors import EXECUTORS
from grasprefine.refinement.objective import OBJECTIVES, Objective
from grasprefine.robots import ROBOTS
from grasprefine.sim.profiles import PROFILES
from grasprefine.types import GraspRect, GraspRefineError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="grasprefine: propose parallel-jaw grasps from an overhead image, test them in MuJoCo, refine failures.",
)
dataset_app = typer.Typer(
    no_args_is_help=True,
    help="Datasets: fetch object meshes (pinned, checksummed); build grasp datasets to learn from.",
)
app.add_typer(dataset_app, name="dataset")


def _print_versions(value: bool) -> None:
    if value:
        from grasprefine.versions import versions_text

        typer.echo(versions_text())
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_versions,
            is_eager=True,
            help="Print the versions of grasprefine, mujoco, torch, numpy and pybullet, and exit.",
        ),
    ] = False,
) -> None:
    """Options before any command (the app's help text is the one given to ``typer.Typer``)."""


DEFAULTS = RunConfig()
"""The run configuration's defaults, quoted in the help texts."""
GRASP_DATASET = DatasetConfig()
"""The grasp dataset's defaults, quoted in the help texts."""


def _names(registry: dict[str, Any]) -> str:
    return ", ".join(registry)


def _choices(registry: dict[str, str]) -> str:
    """Help text listing a registry's names with what each means."""
    return "; ".join(f"{name}: {meaning}" for name, meaning in registry.items()) + "."


ObjectArg = Annotated[
    str,
    typer.Argument(
        metavar="OBJECT",
        help="Object: urdfs:N, box:LxWxH, cylinder:RxH (metres) or a path to an .obj/.stl/.ply mesh in metres.",
    ),
]
RunDirArg = Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run (holds results.sqlite).")]
BackendOpt = Annotated[
    str, typer.Option("--camera-backend", help="Overhead rendering: auto, gl (MUJOCO_GL) or raycast (GL-free).")
]
ProfileOpt = Annotated[
    str,
    typer.Option(
        "--profile",
        help="Physics and sensing: "
        + "; ".join(f"{name}: {profile.summary}" for name, profile in PROFILES.items())
        + f" (default {DEFAULTS.sim.profile}).",
    ),
]
RobotOpt = Annotated[str, typer.Option("--robot", help=f"Gripper mounting: {', '.join(ROBOTS)}.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of text.")]
TrialSeedOpt = Annotated[int, typer.Option("--seed", min=0, help="Seed of the trial perturbations.")]
TrialsOpt = Annotated[int, typer.Option(min=1, help="Trials per grasp (N).")]
ObjectiveOpt = Annotated[
    str, typer.Option("--objective", help=f"What makes a grasp successful: {_choices(OBJECTIVES)}")
]


FallbackOpt = Annotated[
    bool,
    typer.Option(
        "--fallback",
        help="Where the published checks leave no candidate, propose best-effort ones (provenance 'fallback').",
    ),
]


def _labeler(fallback: bool) -> LabelerConfig:
    """The default labeller, with its fallback candidates on when asked for."""
    return dataclasses.replace(DEFAULTS.labeler, fallback=fallback)


def _fail(error: Exception | str) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def command(*names: str, group: typer.Typer = app) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Register a command whose library errors (and missing files) end as one ``error:`` line, exit status 2."""

    def register(function: Callable[..., None]) -> Callable[..., None]:
        @functools.wraps(function)
        def wrapper(*args: Any, **kwargs: Any) -> None:
            try:
                function(*args, **kwargs)
            except (typer.Exit, typer.Abort):
                raise
            except (GraspRefineError, ValueError, OSError, RuntimeError) as error:
                _fail(error)

        group.command(*names)(wrapper)
        return wrapper

    return register


def _emit(as_json: bool, payload: dict[str, Any], lines: Callable[[], list[str]]) -> None:
    """Print ``payload`` as one JSON object, or the text lines."""
    if as_json:
        typer.echo(json.dumps(payload))
    else:
        for line in lines():
            typer.echo(line)


def _objective(name: str) -> Objective:
    if name not in OBJECTIVES:
        _fail(f"--objective {name!r}: choose one of {_names(OBJECTIVES)}")
    return Objective(name)


def _sim_config(backend: str, profile: str, robot: str = DEFAULTS.sim.robot):
    from grasprefine.sim import CameraConfig, SimConfig

    if profile not in PROFILES:
        _fail(f"--profile {profile!r}: choose one of {_names(PROFILES)}")
    return SimConfig(camera=CameraConfig(backend=backend), robot=robot, profile=profile)


def _simulator(spec: str, backend: str, profile: str, robot: str = DEFAULTS.sim.robot):
    from grasprefine.sim import GraspSimulator

    return GraspSimulator(spec, _sim_config(backend, profile, robot))


def _slug(spec: str) -> str:
    """A folder name for an object: a mesh file's stem, or the specification with ':' replaced."""
    return Path(spec).stem if Path(spec).expanduser().is_file() else spec.replace(":", "_")


@command()
def render(
    obj: ObjectArg,
    out: Annotated[Path, typer.Option("--out", help="Folder to write the images into.")],
    camera_backend: BackendOpt = "auto",
    profile: ProfileOpt = DEFAULTS.sim.profile,
    as_json: JsonOpt = False,
) -> None:
    """Settle OBJECT on the table and write the overhead rgb.png, depth.npy, depth.png, mask.png, camera.json
    (and sensed_depth.npy, the depth as the profile's sensor reports it, when it models one)."""
    from grasprefine.outputs import write_overhead

    sim = _simulator(obj, camera_backend, profile)
    sensed = sim.sensed_depth() if sim.config.settings.sensor.enabled else None
    paths = write_overhead(sim.image, out, sensed)
    payload = {
        "object": obj,
        "material": sim.material_dict(),
        "settle_s": sim.settle.time_s,
        "object_pixels": int(sim.image.mask.sum()),
        "backend": sim.image.backend,
        "files": {key: str(path) for key, path in paths.items()},
    }
    _emit(
        as_json,
        payload,
        lambda: [
            f"{obj}: settled in {sim.settle.time_s:.2f} s, {payload['object_pixels']} object pixels "
            f"({sim.image.backend}); wrote {', '.join(p.name for p in paths.values())} to {out}"
        ],
    )


@command()
def grasp(
    obj: ObjectArg,
    rect: Annotated[
        tuple[float, float, float, float],
        typer.Option("--rect", help="Grasp rectangle X Y THETA W: centre pixel, closing axis (deg), opening (px)."),
    ],
    trials: TrialsOpt = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    as_json: JsonOpt = False,
    video: Annotated[Path | None, typer.Option(help="Write a side-view clip of trial 0 (e.g. grasp.mp4).")] = None,
    force: Annotated[bool, typer.Option(help="Try even if the object exceeds the gripper opening.")] = False,
    camera_backend: BackendOpt = "auto",
    robot: RobotOpt = DEFAULTS.sim.robot,
    profile: ProfileOpt = DEFAULTS.sim.profile,
    robust: Annotated[
        int | None,
        typer.Option(
            "--robust",
            min=1,
            metavar="K",
            help="Also estimate robust success sequentially over at most K uncertainty samples (seeded by --seed).",
        ),
    ] = None,
) -> None:
    """Run seeded grasp trials of one rectangle on OBJECT and report outcomes and scores (with --robust K, also
    its robust success)."""
    from grasprefine.robust import estimate_robust
    from grasprefine.sim import ObjectExcludedError

    sim = _simulator(obj, camera_backend, profile, robot)
    grasp_rect = GraspRect(*rect)
    try:
        result = sim.evaluate(grasp_rect, trials=trials, seed=seed, force=force)
    except ObjectExcludedError as excluded:
        payload = {
            "object": obj,
            "excluded": "exceeds gripper opening",
            "min_width_m": excluded.min_width_m,
            "max_opening_m": excluded.max_opening_m,
        }
        message = str(excluded)
        _emit(as_json, payload, lambda: [message])
        return
    if video is not None:
        sim.record_video(grasp_rect, str(video), seed=seed)
    payload = {
        "object": obj,
        "material": sim.material_dict(),
        **result.to_dict(),
        "seed": seed,
        "video": None if video is None else str(video),
    }
    estimate = None
    if robust is not None:
        settings = dataclasses.replace(DEFAULTS.robust, max_samples=robust, min_samples=min(robust, 10))
        estimate = estimate_robust(sim, grasp_rect, settings, seed)
        payload["robust"] = {
            "samples": estimate.samples,
            "successes": estimate.successes,
            "p": estimate.p,
            "ci": list(estimate.ci),
            "mean_score": estimate.mean_score,
        }

    def lines() -> list[str]:
        text = [
            f"{obj} rect {grasp_rect.as_tuple()}: opening {result.world.opening * 1000:.1f} mm"
            + (" (clipped)" if result.world.clipped else "")
        ]
        for index, trial in enumerate(result.trials):
            text.append(
                f"  trial {index}: {trial.outcome.value:15s} rotation {trial.rotation_deg:6.2f}°  "
                f"lift {trial.lift_m * 1000:6.1f} mm  score {trial.score:+.4f}"
                + (f"  sim error: {trial.sim_error}" if trial.sim_error else "")
            )
        text.append(
            f"  {'success' if result.success else 'failure'}, mean score {result.score:+.4f}"
            + (f"; video: {video}" if video else "")
        )
        if estimate is not None:
            low, high = estimate.ci
            text.append(
                f"  robust: {estimate.successes}/{estimate.samples} samples, p {estimate.p:.2f} "
                f"(95 % CI {low:.2f}–{high:.2f}), mean score {estimate.mean_score:+.4f}"
            )
        return text

    _emit(as_json, payload, lines)


@command()
def label(
    obj: Annotated[
        str | None,
        typer.Argument(
            metavar="[OBJECT]",
            help="Object to render and label (as for render); leave out with --depth/--camera for a capture.",
        ),
    ] = None,
    depth: Annotated[
        Path | None,
        typer.Option(help="A real depth image instead of OBJECT: 16-bit PNG in millimetres or .npy in metres."),
    ] = None,
    camera: Annotated[
        Path | None,
        typer.Option(help="The capture's camera file (JSON: fx, fy, cx, cy and height_m or a 4×4 pose)."),
    ] = None,
    as_json: JsonOpt = False,
    out: Annotated[Path | None, typer.Option(help="Folder for overlay.png (default runs/label/NAME).")] = None,
    camera_backend: BackendOpt = "auto",
    profile: ProfileOpt = DEFAULTS.sim.profile,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the modelled sensor's noise.")] = DEFAULTS.seed,
    fallback: FallbackOpt = False,
) -> None:
    """Propose geometric grasp candidates from an overhead depth image, rendered for OBJECT or captured by a real
    camera (--depth and --camera); print them and draw them, magnified around the object, on overlay.png."""
    from grasprefine.outputs import write_png
    from grasprefine.viz import depth_to_rgb, object_view

    if (obj is None) == (depth is None) or (depth is None) != (camera is None):
        _fail("give either OBJECT, or both --depth FILE and --camera FILE")
    if depth is not None and camera is not None:
        from grasprefine.labeling.capture import capture_candidates, load_capture
        from grasprefine.labeling.labeler import label_image

        capture = load_capture(depth, camera)
        gripper = DEFAULTS.sim.gripper
        labels = label_image(capture.depth_m, capture.camera, gripper.max_opening, gripper.pad_size, _labeler(fallback))
        name, picture = str(depth), depth_to_rgb(capture.depth_m)
        candidates = capture_candidates(labels.candidates, capture)
    else:
        from grasprefine.evaluation import label_simulator_image

        sim = _simulator(obj, camera_backend, profile)
        labels = label_simulator_image(sim, _labeler(fallback), seed=seed)
        name, picture = str(obj), sim.image.rgb
        candidates = [c.to_dict() for c in labels.candidates]
    folder = out or Path("runs") / "label" / _slug(name)
    folder.mkdir(parents=True, exist_ok=True)
    jaw = labels.jaw.pad_width_px if labels.jaw else 10.0
    rects = [c.rect for c in labels.candidates]
    overlay = folder / "overlay.png"
    write_png(overlay, object_view(picture, rects, jaw, mask=labels.mask))
    payload = {"object": name, "reason": labels.reason, "candidates": candidates, "overlay": str(overlay)}

    def lines() -> list[str]:
        count = f"{len(labels.candidates)} candidates"
        if labels.candidates and not labels.has_strict_candidates:
            count += ", all fallback ones"
        text = [f"{name}: {count}" + (f" ({labels.reason})" if labels.reason else "")]
        for index, (candidate, entry) in enumerate(zip(labels.candidates, candidates, strict=True)):
            x, y, theta, w = candidate.rect.as_tuple()
            line = (
                f"  {index:3d}: x {x:6.1f}  y {y:6.1f}  θ {theta:+6.1f}°  w {w:5.1f} px  "
                f"({candidate.keypoint_kind}, {candidate.provenance}, "
                f"normal deviation {candidate.normal_deviation_deg:.1f}°)"
            )
            if "camera" in entry:
                centre = ", ".join(f"{v:+.4f}" for v in entry["camera"]["centre_m"])
                line += f"  camera ({centre}) m, opening {entry['camera']['opening_m'] * 1000:.1f} mm"
            text.append(line)
        return [*text, f"overlay: {payload['overlay']}"]

    _emit(as_json, payload, lines)


@command()
def evaluate(
    obj: ObjectArg,
    trials: TrialsOpt = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    threads: Annotated[int | None, typer.Option(min=1, help="Threads for the trials (default: one per core).")] = None,
    as_json: JsonOpt = False,
    out: Annotated[Path | None, typer.Option(help="Folder for overlay.png (default runs/evaluate/OBJECT).")] = None,
    camera_backend: BackendOpt = "auto",
    profile: ProfileOpt = DEFAULTS.sim.profile,
    objective: ObjectiveOpt = DEFAULTS.objective,
    fallback: FallbackOpt = False,
) -> None:
    """Label OBJECT, try every candidate in simulation, and classify the object under the objective."""
    from grasprefine.evaluation import ObjectClass, evaluate_object
    from grasprefine.outputs import write_png
    from grasprefine.viz import OUTCOME_COLOURS, object_view

    judged_by = _objective(objective)
    config = _sim_config(camera_backend, profile)
    evaluation, sim, labels = evaluate_object(
        obj,
        trials=trials,
        seed=seed,
        workers=threads,
        sim_config=config,
        labeler_config=_labeler(fallback),
        objective=judged_by,
    )
    if evaluation.object_class is ObjectClass.ERROR:
        _fail(evaluation.reason)
    payload = evaluation.to_dict()
    if sim is not None:
        payload["material"] = sim.material_dict()
        folder = out or Path("runs") / "evaluate" / _slug(obj)
        folder.mkdir(parents=True, exist_ok=True)
        colours = [OUTCOME_COLOURS[min(r.trials, key=lambda t: t.score).outcome] for r in evaluation.results]
        jaw = labels.jaw.pad_width_px if labels is not None and labels.jaw else 10.0
        rects = [c.rect for c in evaluation.candidates]
        write_png(folder / "overlay.png", object_view(sim.image.rgb, rects, jaw, colours, mask=sim.image.mask))
        payload["overlay"] = str(folder / "overlay.png")

    def lines() -> list[str]:
        text = [f"{obj}: {evaluation.object_class}" + (f" ({evaluation.reason})" if evaluation.reason else "")]
        robust = evaluation.robust or (None,) * len(evaluation.candidates)
        for index, (candidate, result, estimate) in enumerate(
            zip(evaluation.candidates, evaluation.results, robust, strict=True)
        ):
            x, y, theta, w = candidate.rect.as_tuple()
            outcomes = ", ".join(t.outcome.value for t in result.trials)
            line = (
                f"  {index:3d}: ({x:6.1f}, {y:6.1f}, {theta:+6.1f}°, {w:5.1f} px)  {outcomes:45s} "
                f"score {result.score:+.3f}{'  ✓' if result.success else ''}"
            )
            if estimate is not None:
                line += f"  robust {estimate.successes}/{estimate.samples} (p {estimate.p:.2f})" + (
                    "  ✓" if estimate.success else ""
                )
            text.append(line)
        return text + ([f"overlay: {payload['overlay']}"] if "overlay" in payload else [])

    _emit(as_json, payload, lines)


@command()
def refine(
    obj: ObjectArg,
    rect: Annotated[
        tuple[float, float, float, float],
        typer.Option("--rect", help="Start grasp X Y THETA W (pixels, degrees), usually a failed candidate."),
    ],
    refiner: Annotated[str, typer.Option(help=f"Refiner: {_names(REFINERS)}.")] = DEFAULTS.refiners[0],
    budget: Annotated[
        int, typer.Option(min=1, help="Simulated trials allowed (cache hits are free).")
    ] = DEFAULTS.budget,
    refiner_seed: Annotated[int, typer.Option(min=0, help="Seed of the refiner's own randomness.")] = 0,
    trials: TrialsOpt = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    stop_score: Annotated[
        float, typer.Option(help="Stop at a grasp succeeding in all trials with this mean score.")
    ] = DEFAULTS.stop_score,
    as_json: JsonOpt = False,
    out: Annotated[
        Path | None,
        typer.Option(help="Folder for refinement.png (reward curve, start/middle/best) and refinement.json (--json)."),
    ] = None,
    camera_backend: BackendOpt = "auto",
    profile: ProfileOpt = DEFAULTS.sim.profile,
    objective: ObjectiveOpt = DEFAULTS.objective,
) -> None:
    """Refine a start grasp on OBJECT, then verify the best grasp with fresh trials (N; under the robust objective
    K_v fresh uncertainty samples)."""
    from grasprefine.agents import make_refiner, run_refiner
    from grasprefine.refinement import RefinementSession

    judged_by = _objective(objective)
    sim = _simulator(obj, camera_backend, profile)
    start = GraspRect(*rect)
    session = RefinementSession(
        sim, start, trials=trials, seed=seed, budget=budget, stop_score=stop_score, objective=judged_by
    )
    result = run_refiner(make_refiner(refiner), session, seed=refiner_seed)
    payload = result.to_dict() | {"seed": seed, "refiner_seed": refiner_seed}
    if out is not None:
        from grasprefine.plots import save_refinement_figure

        payload["figure"] = str(save_refinement_figure(result, sim, out / "refinement.png"))
        (out / "refinement.json").write_text(json.dumps(payload, indent=2) + "\n")

    def lines() -> list[str]:
        first = result.trials_to_first_success
        robust = result.robust_verification
        verified = (
            f"({', '.join(payload['verification_outcomes'])})"
            if robust is None
            else f"({robust['successes']}/{robust['samples']} fresh samples, p {robust['p']:.2f})"
        )
        centre = (
            f", centre phase {result.centre_moves} moves in {result.centre_trials_used} samples"
            if judged_by is Objective.ROBUST
            else ""
        )
        return [
            f"{obj}: {refiner} from {start.as_tuple()} (score {result.start_result.score:+.3f})",
            f"  best {tuple(round(v, 2) for v in result.best.as_tuple())}: score {result.best_result.score:+.3f}, "
            f"verified {'success' if result.verified_success else 'failure'} {verified}",
            f"  {result.trials_used} trials used, first success "
            f"{'never' if first is None else f'after {first} trials'}{centre}, "
            f"{result.cache_hits}/{result.evaluations} evaluations from the cache, {result.wall_s:.1f} s",
        ] + ([f"  figure: {payload['figure']}", f"  result: {out / 'refinement.json'}"] if out is not None else [])

    _emit(as_json, payload, lines)


@command()
def run(
    out: Annotated[Path, typer.Option("--out", help="Run folder: results.sqlite, config.json, report.md/.html.")],
    dataset: Annotated[
        str | None,
        typer.Option(help=f"urdfs, a folder of URDF objects or of .obj/.stl/.ply meshes (default {DEFAULTS.dataset})."),
    ] = None,
    objects: Annotated[
        int | None, typer.Option(min=1, help=f"Objects sampled from the dataset (default: {DEFAULTS.objects}).")
    ] = None,
    sample_seed: Annotated[
        int | None, typer.Option(min=0, help=f"Seed of the object sample (default: {DEFAULTS.sample_seed}).")
    ] = None,
    refiners: Annotated[
        str | None,
        typer.Option(help=f"Comma-separated refiners of {_names(REFINERS)} (default: {','.join(DEFAULTS.refiners)})."),
    ] = None,
    refine: Annotated[
        str | None,
        typer.Option(
            help=f"Objects to refine: {', '.join(RefineMode)} ({RefineMode.UNGRASPABLE} is the paper's) "
            f"(default: {DEFAULTS.refine})."
        ),
    ] = None,
    trials: Annotated[int | None, typer.Option(min=1, help=f"Trials per grasp (default: {DEFAULTS.trials}).")] = None,
    budget: Annotated[
        int | None, typer.Option(min=1, help=f"Simulated trials per refinement (default: {DEFAULTS.budget}).")
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(
            min=0, help=f"Seed of the trial perturbations, candidate choice and refiners (default: {DEFAULTS.seed})."
        ),
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of settings (command-line options win).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes [default: one per core].")] = None,
    executor: Annotated[str, typer.Option(help=_choices(EXECUTORS))] = next(iter(EXECUTORS)),
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")] = None,
    robot: Annotated[
        str | None, typer.Option(help=f"Gripper mounting: {', '.join(ROBOTS)} (default: {DEFAULTS.sim.robot}).")
    ] = None,
    profile: Annotated[
        str | None, typer.Option(help=f"Simulation profile: {_names(PROFILES)} (default: {DEFAULTS.sim.profile}).")
    ] = None,
    objective: Annotated[
        str | None,
        typer.Option(
            "--objective",
            help=f"What makes a grasp successful: {_choices(OBJECTIVES)} (default: {DEFAULTS.objective}).",
        ),
    ] = None,
    fallback: Annotated[
        bool | None,
        typer.Option(
            "--fallback/--no-fallback",
            help="Fallback candidates where the published checks leave none ([labeler] fallback; default: off).",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Run (or resume) the whole experiment: label, try, classify, refine, verify, store, report."""
    from grasprefine.pipeline import load_config, run_experiment

    if executor not in EXECUTORS:
        _fail(f"--executor {executor!r}: choose one of {_names(EXECUTORS)}")
    if config is not None and not config.is_file():
        _fail(f"--config {config}: no such file")
    if objective is not None:
        _objective(objective)
    settings = load_config(
        config,
        dataset=dataset,
        objects=objects,
        sample_seed=sample_seed,
        refine=refine,
        trials=trials,
        budget=budget,
        seed=seed,
        objective=objective,
        refiners=None if refiners is None else tuple(r.strip() for r in refiners.split(",")),
    )
    if profile is not None and profile not in PROFILES:
        _fail(f"--profile {profile!r}: choose one of {_names(PROFILES)}")
    overrides = {k: v for k, v in (("robot", robot), ("profile", profile)) if v is not None}
    if overrides:
        settings = dataclasses.replace(settings, sim=dataclasses.replace(settings.sim, **overrides))
    if fallback is not None:
        settings = dataclasses.replace(settings, labeler=dataclasses.replace(settings.labeler, fallback=fallback))
    echo = (lambda _: None) if as_json else typer.echo
    run_experiment(settings, out, workers=workers, executor=executor, ray_address=ray_address, echo=echo)
    _finish(out, as_json, comparison=False)


def _finish(folder: Path, as_json: bool, comparison: bool) -> None:
    """Print a finished run's tables and where its report is; exit 1 if objects or refinements errored."""
    from grasprefine.pipeline import RunErrors, open_run
    from grasprefine.report import RunSummary

    with open_run(folder) as opened:
        summary = RunSummary.load(opened)
        errors = RunErrors.of(opened.store)
    payload = {
        "results": str(folder / "results.sqlite"),
        "report": str(folder / "report.html"),
        "errors": {"objects": errors.objects, "refinements": errors.refinements},
        "tables": summary.to_dict(),
    }

    def lines() -> list[str]:
        text = ["", summary.denominator_note(), "", summary.paper_table().markdown()]
        if comparison:
            text += ["", summary.comparison_table().markdown()]
        text += ["", f"report: {folder / 'report.html'} (and report.md)", f"errors: {errors}"]
        return text

    _emit(as_json, payload, lines)
    if errors:
        raise typer.Exit(code=1)


@command()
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
    _emit(as_json, {"markdown": str(markdown), "html": str(html)}, lambda: [f"report: {html} (and {markdown.name})"])


@command()
def robustness(
    run_dir: RunDirArg,
    samples: Annotated[int, typer.Option(min=1, help="Perturbed executions per grasp.")] = 20,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the robustness perturbations.")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Robust success of the start, best geometric and refined grasps of every refined object under larger
    perturbations, with 95 % intervals; updates the report."""
    from grasprefine.fidelity import run_objective
    from grasprefine.fidelity.robustness import record, run_robustness, summary
    from grasprefine.pipeline import open_run
    from grasprefine.report import write_report

    rows = run_robustness(run_dir, samples=samples, seed=seed)
    with open_run(run_dir) as run:
        refiners, objective = list(run.config.refiners), run_objective(run.config)
    _, html = write_report(run_dir)
    payload = {"records": [record(r) for r in rows], "summary": summary(rows, refiners, objective), "report": str(html)}
    _emit(
        as_json,
        payload,
        lambda: (
            [f"objective {objective}, {samples} perturbed executions per grasp, seed {seed}"]
            + [
                f"{r.object} {r.grasp:>16s}: {r.successes}/{r.samples} "
                f"({100 * r.probability:.0f} %, 95 % CI {100 * r.low:.0f}–{100 * r.high:.0f} %)"
                for r in rows
            ]
            + [f"report: {html}"]
        ),
    )


@command()
def transfer(
    run_dir: RunDirArg,
    to: Annotated[str, typer.Option("--to", help=_choices(TARGETS))] = next(iter(TARGETS)),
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

    _emit(
        as_json,
        payload,
        lambda: (
            [f"objective {check.objective}"]
            + [line(name, TransferRate.of([r for r in check.rows if r.refiner == name])) for name in refiners]
            + [line("all refiners", TransferRate.of(check.rows)), f"report: {html}"]
        ),
    )


@command()
def export(
    run_dir: RunDirArg,
    frame: Annotated[str, typer.Option(help=_choices(FRAMES))] = next(iter(FRAMES)),
    out: Annotated[Path | None, typer.Option(help="Folder for grasps_FRAME.json (default RUN_DIR).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Write the run's refined grasps as poses (position, quaternion, opening in metres) to grasps_FRAME.json."""
    from grasprefine.fidelity.export import export_grasps

    entries = export_grasps(run_dir, frame)
    folder = out or run_dir
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"grasps_{frame}.json"
    path.write_text(json.dumps(entries, indent=2) + "\n")
    payload = {"frame": frame, "grasps": len(entries), "path": str(path)}
    _emit(as_json, payload, lambda: [f"{len(entries)} grasps in the {frame} frame: {path}"])


DEMO_OBJECTS = 12
DEMO_BUDGET = 300
DEMO_REFINERS = ("dqn", "cem", "hill", "random")
DEMO_DQN_STEPS = 30
"""The demo's DQN episodes are 30 steps (at most 90 simulated trials), so its budget holds several episodes."""


def demo_config(
    objects: int = DEMO_OBJECTS, budget: int = DEMO_BUDGET, objective: str = DEFAULTS.objective
) -> RunConfig:
    """The demo's run: urdfs objects, every refiner on a failed candidate, a small budget, and a DQN with short
    episodes (so its reward curve spans several episodes within the budget)."""
    dqn = dataclasses.replace(DEFAULTS.dqn, max_steps=DEMO_DQN_STEPS)
    return RunConfig(
        objects=objects,
        refiners=DEMO_REFINERS,
        refine=RefineMode.FAILED.value,
        budget=budget,
        dqn=dqn,
        objective=objective,
    )


@command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Run folder of the demo.")] = Path("runs/demo"),
    objects: Annotated[int, typer.Option(min=1, help="urdfs objects.")] = DEMO_OBJECTS,
    budget: Annotated[int, typer.Option(min=3, help="Simulated trials per refinement.")] = DEMO_BUDGET,
    profile: ProfileOpt = DEFAULTS.sim.profile,
    objective: ObjectiveOpt = DEFAULTS.objective,
    as_json: JsonOpt = False,
) -> None:
    """A small run on built-in objects: every refiner on a failed candidate of each object, reduced budget."""
    from grasprefine.pipeline import run_experiment

    if out.exists() and not out.is_dir():
        _fail(f"--out {out}: exists and is not a folder")
    settings = demo_config(objects, budget, _objective(objective).value)
    settings = dataclasses.replace(settings, sim=_sim_config(settings.sim.camera.backend, profile))
    echo = (lambda _: None) if as_json else typer.echo
    run_experiment(settings, out, echo=echo)
    _finish(out, as_json, comparison=True)


@command("fetch", group=dataset_app)
def dataset_fetch(
    name: Annotated[str, typer.Argument(metavar="NAME", help=f"Dataset: {_names(DATASETS)}.")],
    out: Annotated[Path | None, typer.Option(help="Folder to fill (default data/NAME).")] = None,
    source: Annotated[
        Path | None, typer.Option("--from", help="Copy from this folder (an offline copy) instead of downloading.")
    ] = None,
    url: Annotated[str | None, typer.Option(help="Download from this base URL instead of the pinned source.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Download (or copy with --from) a dataset's pinned files and check each one's SHA-256."""
    from grasprefine.datasets import fetch

    result = fetch(name, out or Path("data") / name, source=source, base_url=url)
    _emit(
        as_json,
        result.to_dict(),
        lambda: [
            f"{name}: {result.fetched} files fetched from {result.source}, {result.present} already present, "
            f"all checksums match; use --dataset {result.folder}"
        ],
    )


@command("grasps", group=dataset_app)
def dataset_grasps(
    out: Annotated[Path, typer.Option(help="Dataset folder: manifest.json and shards/ (resumed when it exists).")],
    urdfs: Annotated[
        str, typer.Option(help="urdfs objects FIRST:STOP (0:800: the training and validation objects; '': none).")
    ] = "0:800",
    objects: Annotated[
        list[str] | None,
        typer.Option("--object", help="Also this object (repeatable); any but urdfs 0–799 is a test object."),
    ] = None,
    candidates: Annotated[
        int, typer.Option(min=1, help="Labeller candidates drawn per object.")
    ] = GRASP_DATASET.candidates_per_object,
    grasps: Annotated[
        int, typer.Option(min=1, help="Grasps per candidate: the candidate and perturbations of it.")
    ] = GRASP_DATASET.grasps_per_candidate,
    trials: TrialsOpt = GRASP_DATASET.trials,
    seed: Annotated[
        int, typer.Option(min=0, help="Seed of the grasp draws (trials use the refinement sessions' seed 0).")
    ] = 0,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    cache: Annotated[
        Path | None, typer.Option(help="SQLite trial cache shared with refinement: read, and extended.")
    ] = None,
    robust: Annotated[
        bool, typer.Option("--robust", help="Also label robust success (10–50 uncertainty samples per grasp).")
    ] = False,
    profile: ProfileOpt = DEFAULTS.sim.profile,
    as_json: JsonOpt = False,
) -> None:
    """Build (or resume) a grasp dataset: grasps around labeller candidates, aligned depth crops, trial labels."""
    import time

    from grasprefine.learning.dataset import build_dataset

    first, sep, stop = urdfs.partition(":")
    if urdfs and not (sep and first.isdigit() and stop.isdigit() and int(first) < int(stop) <= URDF_COUNT):
        _fail(f"--urdfs {urdfs!r}: expected FIRST:STOP with 0 ≤ FIRST < STOP ≤ {URDF_COUNT}")
    specs = [f"urdfs:{i}" for i in range(int(first), int(stop))] if urdfs else []
    specs += list(objects or ())
    if not specs:
        _fail("no objects: give --urdfs FIRST:STOP or --object")
    from grasprefine.robust import RobustConfig

    config = dataclasses.replace(
        GRASP_DATASET,
        candidates_per_object=candidates,
        grasps_per_candidate=grasps,
        trials=trials,
        robust=RobustConfig() if robust else None,
    )
    started = time.perf_counter()
    sim_config = _sim_config(DEFAULTS.sim.camera.backend, profile)
    manifest = build_dataset(out, specs, config, sim_config, seed=seed, workers=workers, cache_path=cache)
    entries = {spec: manifest["objects"][spec] for spec in dict.fromkeys(specs)}
    payload = {
        "folder": str(out),
        "objects": len(entries),
        "splits": {split: sum(e["split"] == split for e in entries.values()) for split in ("train", "val", "test")},
        "grasps": sum(e["grasps"] for e in entries.values()),
        "successes": sum(e["successes"] for e in entries.values()),
        "without_grasps": {spec: e["reason"] for spec, e in entries.items() if e["reason"]},
        "settings_digest": manifest["settings_digest"],
        "seconds": time.perf_counter() - started,
    }
    splits = ", ".join(f"{count} {split}" for split, count in payload["splits"].items())
    _emit(
        as_json,
        payload,
        lambda: [
            f"{out}: {payload['objects']} objects ({splits}), {payload['grasps']} grasps, {payload['successes']} "
            f"succeeded in all {trials} trials, {len(payload['without_grasps'])} objects without grasps; "
            f"settings digest {payload['settings_digest']}; {payload['seconds']:.0f} s"
        ],
    )


@command()
def train(
    data: Annotated[Path, typer.Option(help="Grasp dataset folder (of `dataset grasps`).")],
    out: Annotated[Path, typer.Option(help="Folder to write model.pt, curves.png and training.json into.")],
    seed: Annotated[int, typer.Option(min=0, help="Seed of the initial weights, the batch order and the flips.")] = 0,
    epochs: Annotated[int, typer.Option(min=1, help="Passes over the training grasps.")] = TrainConfig().epochs,
    as_json: JsonOpt = False,
) -> None:
    """Train the grasp-quality network on a dataset's train objects, validated on its val objects."""
    from grasprefine.learning.training import train as train_model
    from grasprefine.learning.training import write_training

    config = TrainConfig(epochs=epochs)
    result = train_model(data, config, seed=seed)
    paths = write_training(result, out)
    record, history = result.model.training, result.history
    best = record["best_epoch"]
    payload = {
        **{name: str(path) for name, path in paths.items()},
        "settings_digest": result.model.settings_digest,
        "grasps": record["grasps"],
        "objects": record["dataset_objects"],
        "best_epoch": best + 1,
        "val_loss": history["val_loss"][best],
        "val_accuracy": history["val_accuracy"][best],
        "val_auc": history["val_auc"][best],
        "seconds": result.seconds,
    }
    _emit(
        as_json,
        payload,
        lambda: [
            f"{paths['model']}: trained on {record['grasps']['train']} grasps of {record['dataset_objects']['train']} "
            f"objects in {result.seconds:.0f} s; best epoch {best + 1} of {len(history['train_loss'])} on "
            f"{record['grasps']['val']} grasps of {record['dataset_objects']['val']} unseen objects: loss "
            f"{payload['val_loss']:.3f}, accuracy {payload['val_accuracy']:.3f}, ROC AUC {payload['val_auc']:.3f}; "
            f"settings digest {payload['settings_digest']}; curves {paths['curves']}"
        ],
    )


def main() -> None:
    """Entry point for ``python -m grasprefine``."""
    app(prog_name="grasprefine")


if __name__ == "__main__":
    sys.exit(main())
