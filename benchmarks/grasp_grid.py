"""Is there a robust success to find? The best robust success on a dense grid of grasps around an object.

A refiner that fails on an object ungraspable by geometry may have missed a good grasp, or there may be none
within its reach. This estimates, in the realistic world under the robust objective, every grasp of a grid
over the refiners' own action space: centres every ``--step`` pixels within ``--radius`` of the object's image
centroid (a square), closing directions every ``--angle-step`` degrees, and the openings of
:data:`OPENINGS_PX` (the widest clipped to the gripper's opening; the ``screen`` refiner's grid is the same but
for that widest, which it takes at the gripper's opening in pixels). Each grasp gets the run's sequential estimate
(samples ``0 …``, seed 0: a bad grasp is rejected after 10 samples); the ``--verify`` best by their
estimate are then verified on 50 fresh samples, as a refinement's best grasp is. The grid's best verified
``p`` says whether a rescue of the object exists on that grid. A second table says what a search that screens
the grid on one sample per grasp, then estimates the few best, would have spent and found.

    python benchmarks/grasp_grid.py urdfs:669 urdfs:100 --workers 2     # ≈ 2–5 min per object on 2 cores

Prints a Markdown table per object and a summary row; the grid is searched in ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import time
from dataclasses import dataclass

import numpy as np

from grasprefine.agents.screen import ScreenConfig
from grasprefine.objectives.robust import RobustConfig, estimate_robust, verify_robust
from grasprefine.sim import Engine, SimConfig, make_engine
from grasprefine.types import GraspRect

SCREEN = ScreenConfig()
"""The ``screen`` refiner's grid settings, this grid's defaults."""
OPENINGS_PX = SCREEN.openings
"""Openings tried, pixels (the labeller's candidates open 45–55 px; the widest are clipped to the gripper's)."""
CONFIG = RobustConfig()
"""The run's robust estimate and verification (the objective's defaults)."""
WORLD = SimConfig(world="realistic")
"""The default world."""
SCREEN_KEEPS = (4, 8, 16)
"""Grasps a one-sample screen of the grid would keep for a full estimate."""


@dataclass(frozen=True)
class Estimated:
    """One grid grasp and its sequential estimate."""

    rect: tuple[float, float, float, float]
    samples: int
    p: float
    mean_score: float
    first_score: float
    """The score of its first sample alone (what a one-sample screen of the grid would see)."""


def grid(spec: str, radius: float, step: float, angle_step: float) -> list[GraspRect]:
    """The grid's grasps of ``spec`` (pixels and degrees; see the module docstring)."""
    sim = make_engine(spec, WORLD)
    rows, cols = np.nonzero(sim.image.mask)
    cx, cy = cols.mean() + 0.5, rows.mean() + 0.5
    offsets = np.arange(-radius, radius + 1e-9, step)
    rects = []
    for theta in np.arange(-90.0, 90.0, angle_step):
        widths = []
        for w in OPENINGS_PX:  # up to the first the gripper cannot open to: wider ones are the same grasp
            widths.append(w)
            if sim.to_world(GraspRect(cx, cy, theta, w)).clipped:
                break
        rects += [GraspRect(cx + dx, cy + dy, theta, w) for w in widths for dx in offsets for dy in offsets]
    return rects


def _estimate(job: tuple[str, list[tuple[float, float, float, float]]]) -> list[Estimated]:
    spec, rects = job
    sim = make_engine(spec, WORLD)
    estimated = []
    for values in rects:
        estimate = estimate_robust(sim, GraspRect(*values), CONFIG, seed=0, workers=1)
        first = estimate.trials[0].score
        estimated.append(Estimated(values, estimate.samples, estimate.p, estimate.mean_score, first))
    return estimated


def search(spec: str, args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """The grid of ``spec`` estimated and its best verified: (table lines, summary cells)."""
    started = time.perf_counter()
    rects = [r.as_tuple() for r in grid(spec, args.radius, args.step, args.angle_step)]
    chunks = [(spec, rects[i :: args.workers * 8]) for i in range(args.workers * 8)]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        estimated = [e for part in pool.map(_estimate, chunks) for e in part]
    best = sorted(estimated, key=lambda e: (e.p, e.mean_score), reverse=True)[: args.verify]
    sim = make_engine(spec, WORLD)
    verified = [verify_robust(sim, GraspRect(*e.rect), CONFIG, seed=0, workers=args.workers) for e in best]
    seconds = time.perf_counter() - started
    lines = [
        f"### {spec}: {len(estimated):,} grid grasps, {sum(e.samples for e in estimated):,} samples, {seconds:.0f} s",
        "",
        "| x, y (px) | θ (°) | w (px) | search samples | search p | verified p (50 fresh) [95 % CI] |",
        "|---|---|---|---|---|---|",
    ]
    for e, v in zip(best, verified, strict=True):
        x, y, theta, w = e.rect
        low, high = v.ci
        verified_cell = f"{v.p:.2f} [{low:.2f}, {high:.2f}]"
        lines.append(f"| {x:.1f}, {y:.1f} | {theta:.1f} | {w:.1f} | {e.samples} | {e.p:.2f} | {verified_cell} |")
    top = max(verified, key=lambda v: v.p)
    at_least = sum(e.p >= CONFIG.target_p for e in estimated)
    lines += ["", *screened(sim, estimated, args.workers)]
    cells = [spec, f"{len(estimated):,}", f"{at_least}", f"{max(e.p for e in estimated):.2f}", f"{top.p:.2f}"]
    return lines, cells


def screened(sim: Engine, estimated: list[Estimated], workers: int) -> list[str]:
    """A model of a one-sample screen of the grid, from the grid's own estimates: every grid grasp's first
    sample, then the full sequential estimate of the ``k`` best by that sample's score (sample 0 shared), the
    best of those by its estimate verified on fresh samples. It leaves out what a refinement adds: the start's
    evaluation, confirmations and the stop rule (the ``screen`` refiner is measured by ``rerefine.py``)."""
    lines = [
        "| screen: best k by one sample, then estimated | samples (grid + the k's estimates) | best of the k: search p "
        "| verified p (50 fresh) |",
        "|---|---|---|---|",
    ]
    ranked = sorted(estimated, key=lambda e: e.first_score, reverse=True)
    for k in SCREEN_KEEPS:
        picks = ranked[:k]
        cost = len(estimated) + sum(e.samples - 1 for e in picks)
        best = max(picks, key=lambda e: (e.p, e.mean_score))
        verified = verify_robust(sim, GraspRect(*best.rect), CONFIG, seed=0, workers=workers)
        lines.append(f"| {k} | {cost:,} | {best.p:.2f} | {verified.p:.2f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("objects", nargs="+", help="object specifications, e.g. urdfs:669")
    parser.add_argument("--radius", type=float, default=SCREEN.radius, help="centres within this of the centroid, px")
    parser.add_argument("--step", type=float, default=SCREEN.step, help="between two centres, px")
    parser.add_argument("--angle-step", type=float, default=SCREEN.angle_step, help="between two directions, degrees")
    parser.add_argument("--verify", type=int, default=5, help="best grid grasps verified on fresh samples")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    args = parser.parse_args()
    print(f"Machine: {platform.machine()}, {mp.cpu_count()} cores; {platform.python_version()}\n")
    summary = [
        "| object | grid grasps | robust successes on the search's samples | best search p | best verified p |",
        "|---|---|---|---|---|",
    ]
    for spec in args.objects:
        lines, cells = search(spec, args)
        print("\n".join(lines) + "\n", flush=True)
        summary.append("| " + " | ".join(cells) + " |")
    print("\n".join(summary))


if __name__ == "__main__":
    main()
