"""Simple searches with the DQN's interface and budget accounting: random walk, hill climbing, CEM.

All evaluate grasps only through the session (so the same trials are charged, cache hits free) and stop
once a grasp meets the session's stop rule, when ``early_stop`` is set (the default, as for the DQN).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from grasprefine import EPISODE_STEPS
from grasprefine.agents.base import EpisodeLog, require_counts, require_fractions, require_positive
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.refinement import MOVES, N_ACTIONS, GraspLattice, RefinementSession
from grasprefine.types import GraspRect, wrap_angle_deg


@dataclass(frozen=True)
class RandomWalkConfig:
    """Random local walk with the 9 actions.

    Attributes:
        episode_steps: steps per walk; each walk after the first starts from the best grasp found so far
            (walks from ``s_init`` alone rarely leave its neighbourhood: 120 moves shift each coordinate by
            only ≈ 5 lattice units, 1σ).
        early_stop: stop once a grasp meets the stop rule.
    """

    episode_steps: int = EPISODE_STEPS
    early_stop: bool = True

    def __post_init__(self) -> None:
        require_counts(self, "episode_steps")


class RandomWalkRefiner(ConfiguredRefiner[RandomWalkConfig]):
    """Uniformly random moves of Table I, in walks of ``episode_steps`` restarted from the best grasp so far."""

    name: ClassVar[str] = "random"
    config_type = RandomWalkConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Walk until the budget is spent or the session is solved (see :class:`Refiner`)."""
        lattice = session.lattice()
        best_offsets = current = np.zeros(4, dtype=np.int64)
        best_rank = session.rank(session.best)
        while not (self.config.early_stop and session.solved):
            current, rewards = best_offsets, []
            for _ in range(self.config.episode_steps):
                current = lattice.step(current, int(rng.integers(N_ACTIONS)))
                result = session.evaluate(lattice.rect(current)).result
                rewards.append(result.score)
                if session.rank(result) > best_rank:
                    best_offsets, best_rank = current, session.rank(result)
                if self.config.early_stop and session.solved:
                    break
            log.end_episode(float(np.mean(rewards)))


@dataclass(frozen=True)
class HillClimbConfig:
    """Greedy hill climbing over the 8 lattice neighbours, with random restarts around the best grasp so far.

    Restarting around the best grasp rather than ``s_init`` (an iterated local search) lets the climb go on
    from where it got to: under the ``robust`` objective a climb often stalls on a grasp whose 10-sample
    estimate was lucky, and restarts around ``s_init`` never leave the start's neighbourhood (on the bar from
    15 px and 30° off, with restarts around ``s_init`` none of 1055 estimates in 9000 samples was a robust
    success; restarting around the best, its refined grasp holds on 50 fresh samples, ``tests/test_objective.py``).

    Attributes:
        restart_radius: restarts are drawn uniformly within ± these lattice units of the best grasp so far
            (x px, y px, θ in 2° units, w in 2 px units).
        early_stop: stop once a grasp meets the stop rule.
    """

    restart_radius: tuple[int, int, int, int] = (12, 12, 12, 6)
    early_stop: bool = True

    def __post_init__(self) -> None:
        if any(radius < 0 for radius in self.restart_radius):
            raise ValueError(f"restart_radius must not be negative, got {self.restart_radius}")


class HillClimbRefiner(ConfiguredRefiner[HillClimbConfig]):
    """Move to the best of the 8 neighbours (all evaluated together) while it improves; else restart near the
    best grasp found so far."""

    name: ClassVar[str] = "hill"
    config_type = HillClimbConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Climb until the budget is spent or the session is solved (see :class:`Refiner`)."""
        lattice = session.lattice()
        best_offsets = current = np.zeros(4, dtype=np.int64)
        best_result = current_result = session.evaluate(lattice.rect(current)).result
        radius = np.asarray(self.config.restart_radius)
        while not (self.config.early_stop and session.solved):
            neighbours = [lattice.step(current, action) for action in MOVES]
            evaluations = session.evaluate_batch([lattice.rect(n) for n in neighbours])
            top = max(range(len(MOVES)), key=lambda i: session.rank(evaluations[i].result))
            if session.rank(evaluations[top].result) > session.rank(current_result):
                current, current_result = neighbours[top], evaluations[top].result
            else:
                current = lattice.clip(best_offsets + rng.integers(-radius, radius + 1))
                current_result = session.evaluate(lattice.rect(current)).result
            if session.rank(current_result) > session.rank(best_result):
                best_offsets, best_result = current, current_result


@dataclass(frozen=True)
class CEMConfig:
    """Cross-entropy method over continuous (x, y, θ, w) around ``s_init`` (as GQ-CNN's CEM policy).

    Attributes:
        samples: grasps sampled per iteration.
        elite_fraction: fraction of the samples that refit the distribution.
        iterations: iterations (None: until the budget is spent).
        initial_std: initial standard deviations (px, px, deg, px).
        min_std: floor of the standard deviations, so the search never collapses to a point.
        smoothing: weight of the new elite statistics against the previous ones.
        early_stop: stop once a grasp meets the stop rule.
    """

    samples: int = 16
    elite_fraction: float = 0.25
    iterations: int | None = None
    initial_std: tuple[float, float, float, float] = (8.0, 8.0, 15.0, 8.0)
    min_std: tuple[float, float, float, float] = (1.0, 1.0, 2.0, 1.0)
    smoothing: float = 0.8
    early_stop: bool = True

    def __post_init__(self) -> None:
        require_counts(self, "samples")
        if self.iterations is not None:
            require_counts(self, "iterations")
        require_fractions(self, "elite_fraction", "smoothing")
        require_positive(self, "initial_std", "min_std")


class CEMRefiner(ConfiguredRefiner[CEMConfig]):
    """Sample grasps from a Gaussian, refit it to the elites, repeat."""

    name: ClassVar[str] = "cem"
    config_type = CEMConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Iterate until the budget is spent or the session is solved (see :class:`Refiner`)."""
        config = self.config
        lattice = session.lattice()
        mean = np.array(session.start.as_tuple())
        std = np.array(config.initial_std)
        elites = max(1, round(config.elite_fraction * config.samples))
        iteration = 0
        while config.iterations is None or iteration < config.iterations:
            samples = mean + std * rng.standard_normal((config.samples, 4))
            rects = [clipped_rect(sample, lattice) for sample in samples]
            results = [e.result for e in session.evaluate_batch(rects)]
            order = sorted(range(len(rects)), key=lambda i: session.rank(results[i]), reverse=True)[:elites]
            chosen = np.array([rects[i].as_tuple() for i in order])
            chosen[:, 2] = mean[2] + np.array([wrap_angle_deg(t - mean[2]) for t in chosen[:, 2]])  # unwrap θ
            mean = config.smoothing * chosen.mean(axis=0) + (1 - config.smoothing) * mean
            spread = chosen.std(axis=0) if elites > 1 else std
            std = np.maximum(config.smoothing * spread + (1 - config.smoothing) * std, config.min_std)
            iteration += 1
            if config.early_stop and session.solved:
                return


def clipped_rect(sample: np.ndarray, lattice: GraspLattice) -> GraspRect:
    """A continuous sample as a rectangle inside the image and the opening range."""
    width, height = lattice.image_size
    x = float(np.clip(sample[0], 0.0, width))
    y = float(np.clip(sample[1], 0.0, height))
    w = float(np.clip(sample[3], lattice.min_width_px, lattice.max_width_px))
    return GraspRect(x, y, float(sample[2]), w)
