"""Commands on one object: ``render``, ``grasp``, ``label``, ``evaluate``, ``refine``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated

import typer

from grasprefine.agents import REFINERS
from grasprefine.cli.common import (
    BUDGET_DEFAULTS,
    DEFAULTS,
    REFINER_DEFAULTS,
    FallbackOpt,
    JsonOpt,
    ObjectArg,
    ObjectiveOpt,
    RefinerSettingOpt,
    TrialSeedOpt,
    TrialsOpt,
    command,
    default_folder,
    emit,
    fail,
    folder_name,
    labeler_config,
    names_of,
    objective_of,
    rect_option,
    rectangle,
    refinement_progress,
    refiner_config,
    simulated,
    world_objective,
)
from grasprefine.objectives import budget_or_default, budget_refusal
from grasprefine.sim import SimConfig
from grasprefine.sim.engines import ENGINES, make_engine
from grasprefine.types import Outcome

ROBUST_KEYS = ("samples", "successes", "p", "ci", "mean_score")
"""The entries of a robust estimate that ``grasp --json`` prints (with ``--robust K``, or by default in a world
judged by robust success)."""


@command
@simulated()
def render(
    obj: ObjectArg,
    out: Annotated[Path, typer.Option("--out", help="Folder to write the images into.")],
    *,
    simulation: SimConfig,
    as_json: JsonOpt = False,
) -> None:
    """Settle OBJECT on the table and write the overhead rgb.png, depth.npy, depth.png, mask.png, camera.json
    (and sensed_depth.npy, the depth as the world's sensor reports it, when it models one)."""
    from grasprefine.outputs import write_overhead

    sim = make_engine(obj, simulation)
    sensed = sim.sensed_depth() if sim.config.settings.sensor.enabled else None
    paths = write_overhead(sim.image, out, sensed)
    payload = {
        "object": obj,
        "world": simulation.world,
        "material": sim.material_dict(),
        "settle_s": sim.settle.time_s,
        "object_pixels": int(sim.image.mask.sum()),
        "backend": sim.image.backend,
        "files": {key: str(path) for key, path in paths.items()},
    }
    emit(
        as_json,
        payload,
        lambda: [
            f"{obj} ({simulation.world} world): settled in {sim.settle.time_s:.2f} s, {payload['object_pixels']} "
            "object pixels "
            f"({sim.image.backend}); wrote {', '.join(p.name for p in paths.values())} to {out}"
        ],
    )


@command
@simulated(robot=True)
def grasp(
    obj: ObjectArg,
    rect: rect_option("Grasp rectangle X Y THETA W: centre pixel, closing axis (deg), opening (px)."),
    trials: TrialsOpt = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    as_json: JsonOpt = False,
    video: Annotated[Path | None, typer.Option(help="Write a side-view clip of trial 0 (e.g. grasp.mp4).")] = None,
    force: Annotated[bool, typer.Option(help="Try even if the object exceeds the gripper opening.")] = False,
    *,
    simulation: SimConfig,
    robust: Annotated[
        int | None,
        typer.Option(
            "--robust",
            min=0,
            metavar="K",
            help="Also estimate robust success sequentially over at most K uncertainty samples (seeded by --seed; "
            f"0: not; default: {DEFAULTS.robust.max_samples} where the world's objective is robust, else 0).",
        ),
    ] = None,
) -> None:
    """Run seeded grasp trials of one rectangle on OBJECT and report outcomes and scores, and its robust success
    where the world judges by it (or with --robust K)."""
    from grasprefine.objectives.robust import estimate_robust
    from grasprefine.sim import ObjectExcludedError

    if video is not None and not ENGINES[simulation.engine].films:
        films = ", ".join(name for name, entry in ENGINES.items() if entry.films)
        fail(f"--video: the {simulation.engine} engine cannot film a trial (use --engine {films})")
    grasp_rect = rectangle(rect)
    sim = make_engine(obj, simulation)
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
        emit(as_json, payload, lambda: [message])
        return
    if video is not None:
        sim.record_video(grasp_rect, str(video), seed=seed)
    payload = {
        "object": obj,
        "world": simulation.world,
        "material": sim.material_dict(),
        **result.to_dict(),
        "seed": seed,
        "video": None if video is None else str(video),
    }
    if robust is None:
        robust = DEFAULTS.robust.max_samples if world_objective(None, simulation.world) == "robust" else 0
    estimate = None
    if robust:
        settings = dataclasses.replace(DEFAULTS.robust, max_samples=robust, min_samples=min(robust, 10))
        estimate = estimate_robust(sim, grasp_rect, settings, seed)
        summary = estimate.to_dict()
        payload["robust"] = {key: summary[key] for key in ROBUST_KEYS}

    def lines() -> list[str]:
        text = [
            f"{obj} ({simulation.world} world{'' if simulation.robot == 'floating' else f', {simulation.robot} arm'}) "
            f"rect {tuple(round(v, 2) for v in grasp_rect.as_tuple())}: opening "
            f"{result.world.opening * 1000:.1f} mm" + (" (clipped)" if result.world.clipped else "")
        ]
        for index, trial in enumerate(result.trials):
            text.append(
                f"  trial {index}: {trial.outcome.value:15s} rotation {trial.rotation_deg:6.2f}°  "
                f"lift {trial.lift_m * 1000:6.1f} mm  score {trial.score:+.4f}"
                + (f"  sim error: {trial.sim_error}" if trial.sim_error else "")
            )
        text.append(
            f"  {len(result.trials)} trial{'s' * (len(result.trials) != 1)}: "
            f"{'success' if result.success else 'failure'} (all must hold), "
            f"mean score {result.score:+.4f}" + (f"; video: {video}" if video else "")
        )
        if estimate is not None:
            low, high = estimate.ci
            verdict = "a robust success" if estimate.success else "not a robust success"
            text.append(
                f"  robust: {estimate.successes}/{estimate.samples} samples, p {estimate.p:.2f} "
                f"(95 % CI {low:.2f}–{high:.2f}), mean score {estimate.mean_score:+.4f}: {verdict} "
                f"(p ≥ {estimate.config.target_p:g})"
            )
        return text

    emit(as_json, payload, lines)


@command
@simulated()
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
    out: Annotated[
        Path | None,
        typer.Option(
            help="Folder for overlay.png (default runs/label/WORLD/OBJECT; a capture's runs/label/capture/DEPTH)."
        ),
    ] = None,
    *,
    simulation: SimConfig,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the modelled sensor's noise.")] = DEFAULTS.seed,
    fallback: FallbackOpt = False,
) -> None:
    """Propose geometric grasp candidates from an overhead depth image, rendered for OBJECT or captured by a real
    camera (--depth and --camera); print them and draw them, magnified around the object, on overlay.png."""
    from grasprefine.outputs import write_png
    from grasprefine.viz import depth_to_rgb, object_view

    if (obj is None) == (depth is None) or (depth is None) != (camera is None):
        fail("give either OBJECT, or both --depth FILE and --camera FILE")
    if depth is not None and camera is not None:
        from grasprefine.labeling.capture import capture_candidates, load_capture
        from grasprefine.labeling.labeler import label_image

        capture = load_capture(depth, camera)
        jaws = simulation.gripper  # the labeller's jaws are the chosen gripper's
        labels = label_image(capture.depth_m, capture.camera, jaws.max_opening, jaws.pad_size, labeler_config(fallback))
        name, picture, world, where = str(depth), depth_to_rgb(capture.depth_m), None, ""
        default = Path("runs") / "label" / "capture" / depth.stem  # a capture is in no world
        candidates = capture_candidates(labels.candidates, capture)
    else:
        from grasprefine.evaluation import label_simulator_image

        sim = make_engine(obj, simulation)
        labels = label_simulator_image(sim, labeler_config(fallback), seed=seed)
        name, picture, world = str(obj), sim.image.rgb, simulation.world
        where = f" ({world} world, {'sensed' if sim.config.settings.sensor.enabled else 'exact'} depth)"
        candidates = [c.to_dict() for c in labels.candidates]
        default = default_folder("label", simulation, folder_name(obj))
    folder = out or default
    folder.mkdir(parents=True, exist_ok=True)
    jaw = labels.jaw.pad_width_px if labels.jaw else 10.0
    # A 1 cm bar on the plane the labeller sized the jaws on (none when it found no object to size them on).
    centimetre = None if labels.jaw is None else labels.jaw.pad_width_px * 0.01 / simulation.gripper.pad_size[1]
    rects = [c.rect for c in labels.candidates]
    overlay = folder / "overlay.png"
    write_png(overlay, object_view(picture, rects, jaw, mask=labels.mask, centimetre_px=centimetre))
    payload = {
        "object": name,
        "world": world,
        "reason": labels.reason,
        "candidates": candidates,
        "overlay": str(overlay),
    }

    def lines() -> list[str]:
        count = f"{len(labels.candidates)} candidates"
        if labels.candidates and not labels.has_strict_candidates:
            count += ", all fallback ones"
        text = [f"{name}{where}: {count}" + (f" ({labels.reason})" if labels.reason else "")]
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

    emit(as_json, payload, lines)


@command
@simulated()
def evaluate(
    obj: ObjectArg,
    trials: TrialsOpt = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    threads: Annotated[int | None, typer.Option(min=1, help="Threads for the trials (default: one per core).")] = None,
    as_json: JsonOpt = False,
    out: Annotated[
        Path | None, typer.Option(help="Folder for overlay.png (default runs/evaluate/WORLD/OBJECT).")
    ] = None,
    *,
    simulation: SimConfig,
    objective: ObjectiveOpt = None,
    fallback: FallbackOpt = False,
) -> None:
    """Label OBJECT, try every candidate in simulation, and classify the object under the objective."""
    from grasprefine.evaluation import ObjectClass, evaluate_object
    from grasprefine.geometry import metres_to_pixels
    from grasprefine.outputs import write_png
    from grasprefine.viz import OUTCOME_COLOURS, VERDICT_COLOURS, object_view

    objective = world_objective(objective, simulation.world)
    judged_by = objective_of(objective, trials)
    evaluation, sim, labels = evaluate_object(
        obj,
        trials=trials,
        seed=seed,
        workers=threads,
        sim_config=simulation,
        labeler_config=labeler_config(fallback),
        objective=judged_by,
    )
    if evaluation.object_class is ObjectClass.ERROR:
        fail(evaluation.reason)
    payload = {"world": simulation.world} | evaluation.to_dict()
    if sim is not None:
        payload["material"] = sim.material_dict()
        folder = out or default_folder("evaluate", simulation, folder_name(obj))
        folder.mkdir(parents=True, exist_ok=True)
        if evaluation.judgements:  # by the objective's verdict (every candidate judged), not by its N trials
            colours = [VERDICT_COLOURS[judgement.success] for judgement in evaluation.judgements]
        else:
            colours = [OUTCOME_COLOURS[min(r.trials, key=lambda t: t.score).outcome] for r in evaluation.results]
        jaw = labels.jaw.pad_width_px if labels is not None and labels.jaw else 10.0
        rects = [c.rect for c in evaluation.candidates]
        centimetre = metres_to_pixels(sim.camera, 0.01, sim.camera.position[2])  # at the table plane
        overlay = object_view(sim.image.rgb, rects, jaw, colours, mask=sim.image.mask, centimetre_px=centimetre)
        write_png(folder / "overlay.png", overlay)
        payload["overlay"] = str(folder / "overlay.png")

    def lines() -> list[str]:
        engine = "" if simulation.engine == "mujoco" else f", {simulation.engine} engine"
        judged = f"{obj} ({simulation.world} world, {objective} objective{engine}): {evaluation.object_class}"
        text = [judged + (f" ({evaluation.reason})" if evaluation.reason else "")]
        judgements = evaluation.judgements or (None,) * len(evaluation.candidates)
        for index, (candidate, result, estimate) in enumerate(
            zip(evaluation.candidates, evaluation.results, judgements, strict=True)
        ):
            x, y, theta, w = candidate.rect.as_tuple()
            outcomes = ", ".join(
                t.outcome.value + (f" in {t.lost_in}" if t.outcome is Outcome.DROPPED else "") for t in result.trials
            )
            line = (
                f"  {index:3d}: ({x:6.1f}, {y:6.1f}, {theta:+6.1f}°, {w:5.1f} px)  {outcomes:45s} "
                f"score {result.score:+.3f}{'  ✓' if result.success else ''}"
            )
            if estimate is not None:  # the objective judges by more than the N trials: its verdict decides
                line += f"  {judged_by.name} {judged_by.describe(estimate)}  " + ("✓" if estimate.success else "✗")
            text.append(line)
        return text + ([f"overlay: {payload['overlay']}"] if "overlay" in payload else [])

    emit(as_json, payload, lines)


@command
@simulated()
def refine(
    obj: ObjectArg,
    rect: rect_option("Start grasp X Y THETA W (pixels, degrees), usually a failed candidate."),
    refiner: Annotated[
        str | None, typer.Option(help=f"Refiner: {names_of(REFINERS)} (default: {REFINER_DEFAULTS}).")
    ] = None,
    budget: Annotated[
        int | None,
        typer.Option(
            min=1,
            help=f"Simulated trials (robust: uncertainty samples) allowed; cache hits are free "
            f"(default: {BUDGET_DEFAULTS}).",
        ),
    ] = None,
    refiner_setting: RefinerSettingOpt = None,
    refiner_seed: Annotated[int, typer.Option(min=0, help="Seed of the refiner's own randomness.")] = 0,
    trials: Annotated[
        int, typer.Option(min=1, help="Trials per grasp (N) of the paper objective (robust: its samples decide).")
    ] = DEFAULTS.trials,
    seed: TrialSeedOpt = DEFAULTS.seed,
    stop_score: Annotated[
        float,
        typer.Option(help="Paper objective: stop at a grasp succeeding in all trials with this mean score."),
    ] = DEFAULTS.stop_score,
    as_json: JsonOpt = False,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Folder for refinement.png (every evaluated grasp's score against trials, start/middle/best) "
            "and refinement.json (--json)."
        ),
    ] = None,
    *,
    simulation: SimConfig,
    objective: ObjectiveOpt = None,
) -> None:
    """Refine a start grasp on OBJECT, then verify the best grasp with fresh trials (N; under the robust objective
    K_v fresh uncertainty samples)."""
    from grasprefine.agents import make_refiner, run_refiner
    from grasprefine.refinement import RefinementSession

    objective = world_objective(objective, simulation.world)
    judged_by = objective_of(objective, trials, stop_score)
    refiner = judged_by.default_refiners[0] if refiner is None else refiner
    settings = refiner_config(refiner, refiner_setting)  # checked before the object is loaded
    refusal = budget_refusal(judged_by, budget)
    if refusal is not None:
        fail(f"--{refusal}")
    start = rectangle(rect)
    sim = make_engine(obj, simulation)
    budget = budget_or_default(judged_by, budget)
    with refinement_progress(budget, judged_by.budget_unit, disable=as_json) as progress:
        session = RefinementSession(sim, start, judged_by, seed=seed, budget=budget, progress=progress)
        result = run_refiner(make_refiner(refiner, settings), session, seed=refiner_seed)
    payload = result.to_dict() | {
        "seed": seed,
        "refiner_seed": refiner_seed,
        "refiner_settings": dataclasses.asdict(settings),
        "budget": budget,
        "world": simulation.world,
    }
    if out is not None:
        from grasprefine.plots import save_refinement_figure

        payload["figure"] = str(save_refinement_figure(result, sim, out / "refinement.png"))
        (out / "refinement.json").write_text(json.dumps(payload, indent=2) + "\n")

    def lines() -> list[str]:
        first = result.trials_to_first_success
        verified = f"({judged_by.describe(result.verification)})"
        centre = (
            f", then {result.centre_moves} moves in {result.centre_trials_used} more {judged_by.budget_unit} "
            "after the search"
            if result.centre_trials_used
            else ""
        )
        return [
            f"{obj} ({simulation.world} world, {objective} objective): {refiner}"
            f"{' (' + ', '.join(refiner_setting) + ')' if refiner_setting else ''} from "
            f"{tuple(round(v, 2) for v in start.as_tuple())} "
            f"({judged_by.describe(result.start_result)}; mean score {result.start_result.score:+.3f})",
            f"  best {tuple(round(v, 2) for v in result.best.as_tuple())}: mean score {result.best_result.score:+.3f}"
            f" over its {len(result.best_result.trials)} {judged_by.budget_unit} in the search, "
            f"verified {'success' if result.verified_success else 'failure'} {verified}",
            f"  {result.trials_used} {judged_by.budget_unit} used, first success "
            f"{'never' if first is None else f'after {first} {judged_by.budget_unit}'}{centre}, "
            f"{result.cache_hits}/{result.evaluations} evaluations from the cache, {result.wall_s:.1f} s",
        ] + ([f"  figure: {payload['figure']}", f"  result: {out / 'refinement.json'}"] if out is not None else [])

    emit(as_json, payload, lines)
