"""Command-line front end: ``grasprefine render | grasp | demo``.

Thin by design: it parses options, calls the library and prints. Library errors are reported as one line
naming the object and the problem, with exit status 2.
"""

from __future__ import annotations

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


def _fail(error: Exception) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def _simulator(spec: str, backend: str):
    from grasprefine.sim import CameraConfig, GraspSimulator, SimConfig

    try:
        return GraspSimulator(spec, SimConfig(camera=CameraConfig(backend=backend)))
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
) -> None:
    """Run seeded grasp trials of one rectangle on OBJECT and report outcomes and scores."""
    from grasprefine.sim import ObjectExcludedError

    sim = _simulator(obj, camera_backend)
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


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Folder for the demo report.")] = Path("runs/demo"),
    seed: Annotated[int, typer.Option(min=0)] = 0,
) -> None:
    """Grasp a few built-in objects from several directions and write a small report."""
    from grasprefine.demo import run_demo

    try:
        report = run_demo(out, seed=seed, echo=typer.echo)
    except GraspRefineError as error:
        _fail(error)
    typer.echo(f"report: {report}")


def main() -> None:
    """Entry point for ``python -m grasprefine``."""
    app(prog_name="grasprefine")


if __name__ == "__main__":
    sys.exit(main())
