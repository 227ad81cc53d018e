"""A refiner that looks over the whole object before it estimates: a grid of grasps, one cheap look at each.

The refiners that start from ``s_init`` search its neighbourhood. On the objects ungraspable by geometry that
they fail, a robust grasp often lies elsewhere: along another closing direction, on another part of the
object (``benchmarks/grasp_grid.py``, docs/benchmarks.md). This refiner lays a grid over the object, centred
on the centroid of its image mask: centres every ``step`` pixels within ``radius``, closing directions every
``angle_step`` degrees, and the openings of ``openings`` up to the gripper's widest. It looks at every grid
grasp once (a grid larger than ``look_share`` of the budget is thinned evenly):
:meth:`~grasprefine.refinement.RefinementSession.screen`, its first ``look_samples`` trials or uncertainty
samples, charged to the budget. Then it evaluates them through the session, the best-scoring look first (the
start grasp's own evaluation comes first, as for every refiner), until one meets the stop rule or the budget
is spent. Under ``robust`` a look's sample is the first sample of the grasp's later estimate and is not
simulated twice; under ``paper`` a look's trial is cached apart from the grasp's N trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from grasprefine.agents.base import EpisodeLog, require_counts
from grasprefine.agents.baselines import clipped_rect
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.refinement import RefinementSession
from grasprefine.types import GraspRect

EVALUATIONS_AFTER_LOOKS = 2
"""Evaluations of the objective's largest cost (``Objective.min_budget``) the looks always leave the budget for."""


@dataclass(frozen=True)
class ScreenConfig:
    """Settings of :class:`ScreenRefiner`.

    The defaults lay 9 centres × 12 directions × up to 6 openings, at most 648 grasps: at the robust
    objective's 1,000 samples the looks take 648 of them. On that grid (``benchmarks/grasp_grid.py``) every
    object of the 300-object run that the local refiners failed has a grasp verifying at p ≥ 0.94; this
    refiner rescued 21 of the run's 25 objects ungraspable by geometry, among them one no local search did
    (docs/benchmarks.md).

    Attributes:
        radius: half the side of the square of centres around the mask's centroid, pixels.
        step: between two centres, pixels.
        angle_step: between two closing directions, degrees (over 180°).
        openings: openings tried, pixels; those beyond the gripper's widest are the widest, tried once.
        look_samples: trials (uncertainty samples) of one look.
        look_share: the looks take at most this share of the session's budget, and always leave room for
            :data:`EVALUATIONS_AFTER_LOOKS` evaluations; a larger grid is thinned evenly (at a budget of 300
            trials under ``paper``, 195 of the 648).
        early_stop: stop once a grasp meets the stop rule.
    """

    radius: float = 4.0
    step: float = 4.0
    angle_step: float = 15.0
    openings: tuple[float, ...] = (45.0, 55.0, 65.0, 75.0, 90.0, 110.0)
    look_samples: int = 1
    look_share: float = 0.65
    early_stop: bool = True

    def __post_init__(self) -> None:
        require_counts(self, "look_samples")
        if self.radius < 0 or self.step <= 0 or not 0 < self.angle_step <= 180 or not self.openings:
            raise ValueError(
                "screen needs radius >= 0, step > 0, 0 < angle_step <= 180 and some openings, got "
                f"{self.radius}, {self.step}, {self.angle_step}, {self.openings}"
            )
        if not 0 < self.look_share <= 1:
            raise ValueError(f"screen look_share must be in (0, 1], got {self.look_share}")


class ScreenRefiner(ConfiguredRefiner[ScreenConfig]):
    """A grid over the object, one look at each grasp, then evaluations of the best looks first."""

    name: ClassVar[str] = "screen"
    config_type = ScreenConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Look at the grid, then evaluate the grasps best look first (see the module docstring); ``rng`` is
        unused (the grid and its order are fixed)."""
        grid = looked = self.grid(session)
        if session.budget is not None:
            room = session.remaining - EVALUATIONS_AFTER_LOOKS * session.objective.min_budget
            most = max(0, min(int(self.config.look_share * session.budget), room) // self.config.look_samples)
            looked = [grid[i] for i in sorted({round(k) for k in np.linspace(0, len(grid) - 1, min(most, len(grid)))})]
        looks = session.screen(looked, self.config.look_samples) if looked else []
        order = sorted(range(len(looked)), key=lambda i: looks[i].score, reverse=True)  # stable: ties in grid order
        for rect in [looked[i] for i in order] or grid:  # no room for looks: the grid in its order
            session.evaluate(rect)
            if self.config.early_stop and session.solved:
                return

    def grid(self, session: RefinementSession) -> list[GraspRect]:
        """The grid's grasps, directions outermost, inside the image and the opening range."""
        config, lattice = self.config, session.lattice()
        rows, cols = np.nonzero(session.simulator.image.mask)
        if len(rows) == 0:  # nothing of the object in view: the grid around the start
            cx, cy = session.start.x, session.start.y
        else:
            cx, cy = float(cols.mean()) + 0.5, float(rows.mean()) + 0.5
        offsets = np.arange(-config.radius, config.radius + 1e-9, config.step)
        widths = sorted({min(w, lattice.max_width_px) for w in config.openings})
        grasps = []
        for theta in np.arange(-90.0, 90.0, config.angle_step):
            for w in widths:
                for dx in offsets:
                    for dy in offsets:
                        grasps.append(clipped_rect(np.array([cx + dx, cy + dy, theta, w]), lattice))
        return grasps
