"""``plan``: ranked, refined grasps from one overhead capture, with no model of the object."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
import typer

from grasprefine.agents import REFINERS
from grasprefine.cli.common import (
    DEFAULTS,
    GripForceOpt,
    GripperOpt,
    JsonOpt,
    RefinerSettingOpt,
    as_option,
    choices,
    command,
    default_folder,
    emit,
    fail,
    names_of,
    refiner_config,
    sim_config,
)
from grasprefine.labeling.capture import Capture
from grasprefine.objectives import make_objective
from grasprefine.planning import METHODS, Plan, PlanConfig, unused_simulation_refusal
from grasprefine.sim.worlds import COMMAND_WORLD, WORLDS
from grasprefine.viz import depth_to_rgb


@command
def plan(
    depth: Annotated[Path, typer.Option(help="Depth image: 16-bit PNG in millimetres or .npy in metres.")],
    camera: Annotated[
        Path, typer.Option(help="Camera file (JSON: fx, fy, cx, cy and height_m or a 4×4 camera-to-world pose).")
    ],
    rgb: Annotated[Path | None, typer.Option(help="Colour image of the same view, drawn under the overlay.")] = None,
    extrinsics: Annotated[
        Path | None,
        typer.Option(help="4×4 camera-to-robot transform (JSON, metres): grasps also in the robot's frame."),
    ] = None,
    method: Annotated[
        str, typer.Option(help=f"How grasps are judged: {choices({n: m.description for n, m in METHODS.items()})}")
    ] = PlanConfig.method,
    refiner: Annotated[
        str | None,
        typer.Option(
            help=f"Refiner of the best candidate when it is not a robust success: {names_of(REFINERS)} "
            f"(default {PlanConfig.refiner})."
        ),
    ] = None,
    budget: Annotated[
        int | None,
        typer.Option(
            min=0,
            help=f"Uncertainty samples the refiner may simulate (default {PlanConfig.budget}; 0: no refinement, "
            f"else at least {make_objective('robust').min_budget}).",
        ),
    ] = None,
    refiner_setting: RefinerSettingOpt = None,
    top: Annotated[int, typer.Option(min=1, help="Grasps to return, best first.")] = PlanConfig.top,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the uncertainty samples and the refiner.")] = 0,
    model: Annotated[
        Path | None,
        typer.Option(help="Learned model of --method network/network-first/both (default: the shipped one)."),
    ] = None,
    mass_kg: Annotated[
        float | None,
        typer.Option(help="The object's mass if known (weighed), kg; default: the world's density × the volume."),
    ] = None,
    friction: Annotated[
        float | None, typer.Option(help="The object's sliding friction if known; default: the world's material.")
    ] = None,
    world: Annotated[
        str, typer.Option(help=f"World the grasps are judged in: {names_of(WORLDS)} (default {COMMAND_WORLD}).")
    ] = COMMAND_WORLD,
    gripper: GripperOpt = DEFAULTS.sim.gripper.model,
    grip_force: GripForceOpt = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Folder for overlay.png and plan.json (default runs/plan/WORLD/DEPTH, the file's stem)."),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """From one overhead depth capture (and no model of the object) to ranked grasps: the rectangle in the
    capture's pixels, the pose in the camera frame (and the robot's with --extrinsics), and each grasp's
    estimated robust success with what it came from."""
    from grasprefine.labeling.capture import load_capture, load_extrinsics
    from grasprefine.planning import plan_capture

    if method not in METHODS:
        fail(f"--method {method!r}: choose one of {names_of(METHODS)}")
    chosen = METHODS[method]
    if model is not None and not chosen.uses_model:
        users = ", ".join(name for name, m in METHODS.items() if m.uses_model)
        fail(f"--model {model}: --method {method} judges by no learned model (these do: {users})")
    simulated = {
        "--refiner": refiner,
        "--budget": budget,
        "--refiner-setting": refiner_setting,
        "--mass-kg": mass_kg,
        "--friction": friction,
        "--grip-force": grip_force,
    }
    given = [option for option, value in simulated.items() if value is not None]
    unused = unused_simulation_refusal(method, given, "--method")
    if unused is not None:
        fail(unused)
    refiner = PlanConfig.refiner if refiner is None else refiner
    settings = refiner_config(refiner, refiner_setting)
    try:
        config = PlanConfig(
            method=method,
            refiner=refiner,
            refiner_config=settings,
            budget=PlanConfig.budget if budget is None else budget,
            top=top,
            seed=seed,
            mass_kg=mass_kg,
            friction=friction,
            model_path=model,
        )
    except ValueError as error:  # a budget too small for one grasp, a mass of 0 …: refused before the capture is read
        fail(as_option(error, {"budget": budget, "mass_kg": mass_kg, "friction": friction}))
    capture = load_capture(depth, camera)
    transform = None if extrinsics is None else load_extrinsics(extrinsics)
    picture = _picture(capture, rgb)  # checked before minutes of planning
    simulation = sim_config("auto", world, gripper=gripper, grip_force=grip_force)
    progress = None if as_json else (lambda stage: typer.echo(f"… {stage}", err=True))
    result = plan_capture(capture, config, simulation, transform, progress=progress)
    payload = result.to_dict() | {"depth": str(depth)}
    folder = out or default_folder("plan", simulation, depth.stem)
    payload["overlay"] = str(_write_overlay(result, capture, picture, simulation.gripper.pad_size[1], folder))
    (folder / "plan.json").write_text(json.dumps(payload, indent=2) + "\n")

    def lines() -> list[str]:
        figures = result.reconstruction
        seen = "the reconstruction's image" if result.labelled_reconstruction else "the capture"
        text = [
            f"{depth}: {len(result.grasps)} grasp{'s' * (len(result.grasps) != 1)} ({result.world} world, "
            f"robust objective, method {result.method}; {result.candidates} labeller candidates on {seen}, "
            f"{result.seconds['total']:.1f} s)"
        ]
        if result.fallback is not None:
            text.append(f"  judged on the reconstruction: the network cannot judge this capture ({result.fallback})")
        if figures is not None:
            text.append(
                f"  reconstruction: {figures['height_m'] * 1000:.0f} mm high, {figures['footprint_cm2']:.0f} cm² "
                f"footprint, {figures['mass_kg'] * 1000:.0f} g and friction {figures['friction']:.2f} "
                f"({'given: ' + ', '.join(figures['given']) if figures['given'] else 'assumed'})"
            )
        text.append("  it cannot know: " + "; ".join(result.assumptions))
        for rank, grasp in enumerate(result.grasps):
            x, y, theta, w = grasp.rect.as_tuple()
            judged = (
                f"p {grasp.p:.2f} predicted"
                if grasp.ci is None
                else f"p {grasp.p:.2f} [{grasp.ci[0]:.2f}, {grasp.ci[1]:.2f}] of {grasp.samples} samples "
                + ("✓" if grasp.success else "✗")
            )
            centre = ", ".join(f"{v:+.4f}" for v in grasp.camera.centre_m)
            line = (
                f"  {rank}: {judged}  "
                f"x {x:6.1f}  y {y:6.1f}  θ {theta:+6.1f}°  w {w:5.1f} px  camera ({centre}) m, "
                f"opening {grasp.camera.opening_m * 1000:.1f} mm  ({grasp.source})"
            )
            if grasp.robot is not None:
                line += "  robot (" + ", ".join(f"{v:+.4f}" for v in grasp.robot.centre_m) + ") m"
            text.append(line)
        return [*text, f"overlay: {payload['overlay']}", f"plan: {folder / 'plan.json'}"]

    emit(as_json, payload, lines)


def _picture(capture: Capture, rgb: Path | None) -> np.ndarray:
    """What the overlay is drawn on: the colour image of the same view, or the capture's depth."""
    if rgb is None:
        return depth_to_rgb(capture.depth_m)
    image = cv2.imread(str(rgb), cv2.IMREAD_COLOR)
    if image is None or image.shape[:2] != capture.depth_m.shape:
        fail(f"--rgb {rgb}: must be a colour image of the depth image's size {capture.depth_m.shape[::-1]}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _write_overlay(result: Plan, capture: Capture, picture: np.ndarray, pad_m: float, folder: Path) -> Path:
    """The planned grasps (best first, numbered) drawn on ``picture`` around the object, with a 1 cm scale bar at
    the object's depth."""
    from grasprefine.geometry import metres_to_pixels
    from grasprefine.outputs import write_png
    from grasprefine.viz import object_view

    depth = float(np.median([g.camera.centre_m[2] for g in result.grasps]))
    centimetre = metres_to_pixels(capture.camera, 0.01, depth)
    jaw = metres_to_pixels(capture.camera, pad_m, depth)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "overlay.png"
    write_png(path, object_view(picture, [g.rect for g in result.grasps], jaw, centimetre_px=centimetre))
    return path


@command
def serve(
    host: Annotated[str, typer.Option(help="Address to listen on (loopback unless told otherwise).")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=1, max=65535, help="TCP port.")] = 8000,
    threads: Annotated[int, typer.Option(min=1, help="Plans computed at once (a thread of this process each).")] = 1,
    queue: Annotated[int, typer.Option(min=0, help="Plans that may wait for a thread; beyond: 'busy' (503).")] = 2,
    max_request_mb: Annotated[float, typer.Option(min=0.001, help="Largest request body, MiB.")] = 16.0,
    world: Annotated[
        str, typer.Option(help=f"Default world of the plans: {names_of(WORLDS)} (a request may choose).")
    ] = COMMAND_WORLD,
    gripper: GripperOpt = DEFAULTS.sim.gripper.model,
    grip_force: GripForceOpt = None,
) -> None:
    """Serve the planner of `plan` over HTTP for a robot's computer: POST /plan (depth and camera in, the plan
    --json document out), GET /health, the OpenAPI schema at /openapi.json (docs/planning.md has a client)."""
    try:
        import uvicorn

        from grasprefine.planning.service import ServiceConfig, make_app
    except ImportError as exc:
        fail(f"serve needs the serve extra ({exc.name} is missing): pip install 'grasprefine[serve]'")
    simulation = sim_config("auto", world, gripper=gripper, grip_force=grip_force)
    config = ServiceConfig(threads, queue, round(max_request_mb * 1024 * 1024), simulation)
    typer.echo(f"grasprefine planner on http://{host}:{port} ({threads} plans at once, {queue} queued)", err=True)
    uvicorn.run(make_app(config), host=host, port=port, log_level="warning")
