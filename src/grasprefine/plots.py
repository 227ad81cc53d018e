"""Figures of a refinement (the paper's Fig. 4/5): the search against its trials and the grasps on the image.

Matplotlib is used through its object-oriented API (no pyplot state, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from grasprefine.agents import RefinementResult
from grasprefine.geometry import metres_to_pixels
from grasprefine.objectives import Judgement, make_objective
from grasprefine.sim import Engine
from grasprefine.types import GraspRect
from grasprefine.viz import OUTCOME_COLOURS, crop_box, draw_grasps


def middle_grasp(result: RefinementResult) -> GraspRect:
    """The best grasp found by the half-way point of the search (the paper's "during training" panel)."""
    half = result.history[: max(1, len(result.history) // 2)]
    rect, _, _ = max(half, key=lambda item: (item[2], item[1]))
    return GraspRect(*rect)


MIDDLE_COLOUR = (30, 144, 255)
"""RGB colour of the figure's middle grasp (not judged on its own)."""


def verdict_colour(grasp: Judgement) -> tuple[int, int, int]:
    """A judged grasp's colour: where it succeeded (under ``robust``: p̂ at the target or above, some samples
    failing), the outcome of its worst successful trial (green, or yellow where it held the object rotated);
    else its worst trial's (how it failed)."""
    trials = [trial for trial in grasp.trials if trial.success] if grasp.success else grasp.trials
    return OUTCOME_COLOURS[min(trials, key=lambda trial: trial.score).outcome]


def refinement_figure(result: RefinementResult, sim: Engine) -> Figure:
    """The search against its cost above the start, middle and best grasps.

    Top: the score of every evaluated grasp (successful ones filled) against the simulated trials (in the unit of
    the result's objective's budget) spent when it was judged, the best score so far as a line, and, for a search
    of several episodes, each episode's end and its average reward (the paper's Fig. 4/5 curve on the same
    axis), and a shaded span where the search took cheap looks (``look_spans``)."""
    unit = make_objective(result.objective).budget_unit
    figure = Figure(figsize=(10, 5.6), layout="constrained")
    grid = figure.add_gridspec(2, 3, height_ratios=[1.0, 1.0])
    curve = figure.add_subplot(grid[0, :])
    spent = np.asarray(result.history_trials or range(1, len(result.history) + 1), dtype=float)
    scores = np.asarray([score for _, score, _ in result.history])
    succeeded = np.asarray([success for _, _, success in result.history], dtype=bool)
    curve.step(spent, np.maximum.accumulate(scores), where="post", color="tab:blue", label="best score so far")
    curve.plot(spent[~succeeded], scores[~succeeded], "o", mfc="none", color="0.45", ms=4, label="evaluated grasp")
    curve.plot(spent[succeeded], scores[succeeded], "o", color="tab:green", ms=4, label="evaluated grasp, success")
    looked = sum(grasps for _, _, grasps in result.look_spans)
    looks_cost = sum(end - begin for begin, end, _ in result.look_spans)
    for index, (begin, end, _) in enumerate(result.look_spans):
        label = f"cheap looks ({looked} grasps, {looks_cost} {unit})" if index == 0 else None
        curve.axvspan(begin, end, color="tab:purple", alpha=0.12, lw=0, gid="looks", label=label)
    if len(result.episode_ends) > 1:
        begins = [0, *result.episode_ends[:-1]]
        for index, (begin, end) in enumerate(zip(begins, result.episode_ends, strict=True)):
            curve.axvline(end, color="0.8", lw=0.8, zorder=0, gid="episode end")
            label = "episode average reward (episode ends: grey lines)" if index == 0 else None
            curve.hlines(result.episode_rewards[index], begin, end, color="tab:orange", lw=2, label=label)
    curve.set_xlabel(f"simulated {unit} spent by the search" if result.history_trials else "grasp evaluation")
    curve.set_ylabel("mean score (paper eq. 1)")  # over the trials or samples the x axis counts
    curve.set_xlim(left=0)
    curve.set_ylim(-1.05, 1.05)
    curve.grid(alpha=0.3)
    curve.legend(loc="best", fontsize=8)
    curve.set_title(
        f"{result.refiner} on {result.object}: {len(result.history)} grasps evaluated, {result.trials_used} {unit}, "
        f"{'verified success' if result.verified_success else 'not verified'}"
    )
    jaw = metres_to_pixels(sim.camera, sim.config.gripper.pad_size[1], sim.camera.position[2])
    centimetre = metres_to_pixels(sim.camera, 0.01, sim.camera.position[2])  # at the table plane
    panels = [
        ("start", result.start, result.start_result),
        ("middle", middle_grasp(result), None),
        ("best", result.best, result.verification or result.best_result),
    ]
    top, bottom, left, right = crop_box(sim.image.rgb.shape, [rect for _, rect, _ in panels], sim.image.mask)
    for column, (title, rect, grasp) in enumerate(panels):
        axis = figure.add_subplot(grid[1, column])
        colour = MIDDLE_COLOUR if grasp is None else verdict_colour(grasp)
        drawn = draw_grasps(sim.image.rgb, [rect], jaw, [colour], numbered=False)
        axis.imshow(drawn[top:bottom, left:right])
        bar_y = (bottom - top) * 0.94
        axis.plot([4, 4 + centimetre], [bar_y, bar_y], color="white", lw=3, solid_capstyle="butt")
        axis.text(6 + centimetre, bar_y, "1 cm", color="white", va="center", fontsize=8)
        x, y, theta, w = rect.as_tuple()
        axis.set_title(f"{title}: ({x:.0f}, {y:.0f}, {theta:+.0f}°, {w:.0f})", fontsize=9)
        axis.set_axis_off()
    return figure


def save_refinement_figure(result: RefinementResult, sim: Engine, path: Path) -> Path:
    """Write :func:`refinement_figure` to ``path`` (PNG)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    refinement_figure(result, sim).savefig(path, dpi=110)
    return path
