"""``grasprefine demo``: grasp a few built-in objects through their centroid from four directions.

Each object is settled and imaged; for each direction the grasp centre is the object's centroid in the image
and the opening spans the object's mask along that direction plus a margin. Every grasp runs the default
three seeded trials. The demo writes ``report.md`` with the outcomes and one overlay image per object.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from grasprefine.outputs import write_png
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect, GraspResult
from grasprefine.viz import OUTCOME_COLOURS, draw_grasps

DEMO_OBJECTS = (
    "box:0.04x0.04x0.04",
    "cylinder:0.025x0.08",
    "box:0.2x0.03x0.03",
    "urdfs:1",
    "urdfs:3",
    "box:0.15x0.15x0.05",
)
"""Objects that ship with the installed packages (primitives and ``pybullet_data`` random URDFs)."""
DEMO_DIRECTIONS_DEG = (0.0, 45.0, 90.0, -45.0)
MARGIN_PX = 16.0


def centroid_grasps(sim: GraspSimulator) -> list[GraspRect]:
    """One rectangle per demo direction through the mask centroid, opening = mask span + margin (pixels)."""
    rows, cols = np.nonzero(sim.image.mask)
    points = np.stack([cols + 0.5, rows + 0.5], axis=1)
    centre = points.mean(axis=0)
    rects = []
    for theta in DEMO_DIRECTIONS_DEG:
        axis = GraspRect(0, 0, theta, 1).axis()
        span = points @ axis
        rects.append(GraspRect(centre[0], centre[1], theta, float(np.ptp(span)) + MARGIN_PX))
    return rects


def run_demo(out: Path, seed: int = 0, echo: Callable[[str], None] = print) -> Path:
    """Run the demo, write ``out/report.md`` and overlays, and return the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# grasprefine demo",
        "",
        f"Seed {seed}; 3 trials per grasp; grasps through the object's image centroid.",
        "",
        "| object | θ (deg) | w (px) | opening (mm) | outcomes | mean score | success |",
        "|---|---|---|---|---|---|---|",
    ]
    for spec in DEMO_OBJECTS:
        sim = GraspSimulator(spec)
        if sim.exceeds_gripper:
            echo(f"{spec}: excluded, narrowest width {sim.min_width_m * 1000:.0f} mm exceeds the gripper opening")
            lines.append(f"| {spec} | – | – | – | excluded: exceeds gripper opening | – | – |")
            continue
        results = [sim.evaluate(rect, trials=3, seed=seed) for rect in centroid_grasps(sim)]
        for result in results:
            lines.append(_row(spec, result))
            echo(
                f"{spec}: θ={result.rect.theta:+.0f}° → {', '.join(t.outcome.value for t in result.trials)}, "
                f"score {result.score:+.3f}"
            )
        overlay = draw_grasps(
            sim.image.rgb,
            [r.rect for r in results],
            jaw_size_px=sim.config.gripper.pad_size[1] * sim.camera.fx / sim.camera.position[2],
            colours=[OUTCOME_COLOURS[min(r.trials, key=lambda t: t.score).outcome] for r in results],
        )
        write_png(out / _overlay_name(spec), overlay)
    lines += [
        "",
        "Overlays (colour = worst trial's outcome: green stable, yellow rotated, orange dropped, red no lift):",
        "",
    ]
    lines += [f"![{s}]({_overlay_name(s)})" for s in DEMO_OBJECTS if (out / _overlay_name(s)).exists()]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _overlay_name(spec: str) -> str:
    return f"{spec.replace(':', '_')}.png"


def _row(spec: str, result: GraspResult) -> str:
    outcomes = ", ".join(t.outcome.value for t in result.trials)
    rect = result.rect
    return (
        f"| {spec} | {rect.theta:+.0f} | {rect.w:.0f} | {result.world.opening * 1000:.1f} | {outcomes} | "
        f"{result.score:+.3f} | {'yes' if result.success else 'no'} |"
    )
