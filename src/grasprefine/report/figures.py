"""The report's figures, drawn from the results database with matplotlib's object-oriented API."""

from __future__ import annotations

import io
from collections.abc import Sequence

import cv2
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from grasprefine.store import RefinementRow
from grasprefine.types import GraspRect
from grasprefine.viz import object_view

REWARD_CURVES = 4
"""Objects whose average reward per episode is plotted, per refiner."""


def png_bytes(figure: Figure) -> bytes:
    """A figure as PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def reward_curves(refinements: list[RefinementRow], refiners: list[str]) -> Figure | None:
    """Average reward per episode (paper Fig. 4/5) for the first few refined objects of each refiner that ran
    several episodes on some object (a refiner of one episode per object has no curve to show)."""
    episodic = [r for r in refiners if any(len(x.episode_rewards) > 1 for x in refinements if x.refiner == r)]
    if not episodic:
        return None
    figure = Figure(figsize=(5 * len(episodic), 3.4), layout="constrained")
    for column, refiner in enumerate(episodic):
        axis = figure.add_subplot(1, len(episodic), column + 1)
        mine = [r for r in refinements if r.refiner == refiner and r.episode_rewards][:REWARD_CURVES]
        for row in mine:
            rewards = row.episode_rewards
            axis.plot(np.arange(1, len(rewards) + 1), rewards, marker="o", label=row.object)
        axis.set_title(refiner)
        axis.set_xlabel("episode")
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        axis.set_ylabel("average reward")
        axis.set_ylim(-1.05, 1.05)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc="best")
    return figure


def trials_histogram(
    refinements: list[RefinementRow],
    refiners: list[str],
    first_success: str,
    errored: dict[str, int],
    unit: str,
) -> Figure | None:
    """Histogram of the trials (``unit``: what the budget counts) until the first success (``first_success``:
    what that is, a phrase for the title) of the verified refinements, per refiner; the legend gives how many of
    the objects the refiner was given that is (its refinements and ``errored``, the objects it raised on)."""
    data = {
        r: [
            x.trials_to_first_success
            for x in refinements
            if x.refiner == r and x.verified_success and x.trials_to_first_success is not None
        ]
        for r in refiners
    }
    totals = {r: sum(x.refiner == r for x in refinements) + errored.get(r, 0) for r in refiners}
    if not any(data.values()):
        return None
    figure = Figure(figsize=(6.4, 3.6), layout="constrained")
    axis = figure.add_subplot()
    top = max(max(v) for v in data.values() if v)
    bins = np.linspace(0, top, 21) if top > 0 else 10
    shown = [refiner for refiner, values in data.items() if values]
    axis.hist(  # bars of the refiners side by side in each bin, not overdrawn
        [data[r] for r in shown],
        bins=bins,
        label=[f"{r} ({len(data[r])}/{totals[r]} verified)" for r in shown],
    )
    axis.set_title(f"first success: {first_success}", fontsize=9, wrap=True)
    axis.set_xlabel(f"simulated {unit} to the first success")
    axis.set_ylabel("verified refinements")
    axis.yaxis.set_major_locator(MaxNLocator(integer=True))
    axis.legend(fontsize=8)
    return figure


def overlay(
    image_png: bytes,
    start: GraspRect,
    best: GraspRect,
    verified: bool,
    jaw_px: float,
    centimetre_px: float,
    framed: Sequence[GraspRect],
) -> bytes:
    """The overhead image around ``framed`` (every grasp shown of the object, so its views match), magnified:
    start in red, best in green (verified) or orange, jaws ``jaw_px`` wide and a 1 cm scale bar of
    ``centimetre_px`` (pixels of the image, at the table plane)."""
    image = cv2.cvtColor(cv2.imdecode(np.frombuffer(image_png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    colours = [(220, 40, 40), (40, 200, 60) if verified else (250, 120, 20)]
    crop = object_view(
        image,
        [start, best],
        jaw_px,
        colours,
        numbered=False,
        min_side_px=240,
        centimetre_px=centimetre_px,
        framed=framed,
    )
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(crop, cv2.COLOR_RGB2BGR))
    return encoded.tobytes() if ok else b""
