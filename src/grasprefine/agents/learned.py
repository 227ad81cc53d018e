"""A refiner that has learned across objects: a grasp-quality network proposes, the simulator verifies.

Each iteration draws ``proposals`` grasps on the refinement lattice around ``s_init`` (half from a Gaussian
that the search refits, half uniformly over the refinement neighbourhood), scores their aligned depth crops
with the network in one batch, and simulates the ``per_iteration`` best (never one within ``min_separation``
of a grasp already simulated) through the session, which charges the budget and caches.

Feedback: what the simulator answered corrects the network on this object. Each simulated grasp ``i`` adds
``k(d) (y_i − p_i)`` to the predicted success probability of every proposal at (kernel-scaled) distance ``d``,
with ``y_i`` its fraction of successful trials, ``p_i`` the network's prediction for it and ``k`` a Gaussian
kernel; the Gaussian is then refitted to the best proposals under the corrected score (the cross-entropy
method run on the model instead of the simulator). The search stops by the session's stop rule.

Where the network's picks do not pay (``fallback_after`` samples spent and the stop rule not met), the rest of
the budget goes to the cross-entropy method on the simulator (:class:`~grasprefine.agents.baselines.CEMRefiner`,
from ``s_init``, the grasps simulated so far free from the session's cache).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from grasprefine.agents.base import EpisodeLog, require_counts, require_fractions, require_positive
from grasprefine.agents.baselines import CEMConfig, CEMRefiner
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.agents.threads import torch_threads
from grasprefine.refinement import STEP, GraspLattice, RefinementSession
from grasprefine.types import GraspRect, GraspResult, wrap_angle_deg

if TYPE_CHECKING:
    from grasprefine.learning.model import SavedModel


class PhysicsMismatchWarning(UserWarning):
    """The model was trained on simulations under other settings than the session's."""


class ObjectiveMismatchWarning(UserWarning):
    """The model learned another objective than the session's (e.g. the paper's N-trial success, searched for
    robust success), or no shipped model matches the session's world and objective."""


@dataclass(frozen=True)
class LearnedConfig:
    """Settings of :class:`LearnedRefiner`.

    Attributes:
        model_path: the model file (None: the pretrained model shipped with the package for the session's world
            and objective, :data:`~grasprefine.learning.model.SHIPPED_MODELS`; the paper world's where none
            ships, with an :class:`ObjectiveMismatchWarning`).
        proposals: grasps scored by the network per iteration.
        per_iteration: grasps simulated per iteration.
        offset: half-widths of the neighbourhood of ``s_init`` that uniform proposals cover
            (x px, y px, θ deg, w px).
        initial_std: the refitted Gaussian's initial standard deviations (px, px, deg, px).
        min_std: floor of its standard deviations.
        elite_fraction: fraction of the proposals that refit the Gaussian.
        smoothing: weight of the new elite statistics against the previous ones.
        kernel: length scales of the feedback kernel and of ``min_separation`` (px, px, deg, px).
        min_separation: proposals closer than this (in kernel units) to a simulated grasp are not simulated.
        score_weight: weight of the predicted mean score in the ranking, beside the success probability.
        early_stop: stop once a grasp meets the stop rule.
        fallback_after: the stop rule not met, the first iteration that begins with at least this many samples
            (simulated trials) spent hands the rest of the budget to CEM on the simulator, with CEM's default
            settings from ``s_init`` (an evaluation under ``robust`` spends many samples, so the hand-over comes
            at or past this count); None: the network's picks to the end.
        torch_threads: PyTorch CPU threads while the network scores proposals (1: with one worker per core,
            more threads per process contend for the cores and slow every worker; see docs/benchmarks.md).
        confirm: whether a success the network's search finds is confirmed on fresh samples, where the
            objective confirms (``robust``: :attr:`~grasprefine.objectives.robust.RobustConfig.confirm`; the
            start, a CEM fallback and the centre phase confirm as the objective says). Off by default: the
            search compares a few proposals, not hundreds, and on 101 unseen starts in the realistic world it
            verified the same 99 without the confirmation, in 15 % fewer samples (docs/benchmarks.md, "31 more
            unseen starts"). A run saved before this setting existed resumes with it on, as it ran.
        centre: whether the objective's finish follows a search that met the stop rule (``robust``: the centre
            phase, :attr:`~grasprefine.objectives.robust.RobustConfig.centre_budget`), a CEM fallback's
            included. Off by default: on the same 101 starts the refinements with the centre phase spent 2.7
            times the samples of those without (start, search and centre phase) and verified 98 where the
            search's own grasps verified 99, with as many holding in PyBullet (docs/benchmarks.md, "The centre
            phase after the learned refiner"). A run saved before this setting existed resumes with it on, as
            it ran.
    """

    model_path: str | None = None
    proposals: int = 128
    per_iteration: int = 1
    offset: tuple[float, float, float, float] = (20.0, 20.0, 45.0, 20.0)
    initial_std: tuple[float, float, float, float] = (8.0, 8.0, 20.0, 8.0)
    min_std: tuple[float, float, float, float] = (1.0, 1.0, 2.0, 2.0)
    elite_fraction: float = 0.1
    smoothing: float = 0.7
    kernel: tuple[float, float, float, float] = (3.0, 3.0, 8.0, 6.0)
    min_separation: float = 0.5
    score_weight: float = 0.1
    early_stop: bool = True
    fallback_after: int | None = None
    torch_threads: int = 1
    confirm: bool = False
    centre: bool = False

    def __post_init__(self) -> None:
        require_counts(self, "proposals", "per_iteration", "torch_threads")
        require_fractions(self, "elite_fraction", "smoothing")
        require_positive(self, "initial_std", "min_std", "kernel")
        if not all(0 <= value < math.inf for value in (*self.offset, self.min_separation)):
            raise ValueError(
                f"offset and min_separation must be finite and not negative, got {self.offset}, {self.min_separation}"
            )
        if self.fallback_after is not None and self.fallback_after < 1:
            raise ValueError(
                f"learned fallback_after must be a positive sample count or None, got {self.fallback_after}"
            )


class LearnedRefiner(ConfiguredRefiner[LearnedConfig]):
    """The grasp-quality network's proposals, verified in simulation, corrected by what it answers."""

    name: ClassVar[str] = "learned"
    config_type = LearnedConfig

    @property
    def finishes(self) -> bool:
        """Whether the objective's finish (the centre phase) follows a search that met the stop rule."""
        return self.config.centre

    @property
    def model(self) -> SavedModel:
        """The configured model, or the one shipped for the paper world (loaded on first use)."""
        return self.model_for("paper", "paper")

    def model_for(self, world: str, objective: str) -> SavedModel:
        """The model for a session in ``world`` under ``objective``: the configured file (warning if it learned
        another objective), else the shipped one for them, else the paper world's, saying so; each file read once
        per process.
        Both warnings are :class:`ObjectiveMismatchWarning`."""
        from grasprefine.learning.model import default_model_path, shared_model, shipped_model_path

        path = None if self.config.model_path is None else Path(self.config.model_path)
        path = path or shipped_model_path(world, objective)
        if path is None:
            warnings.warn(
                f"no learned model ships for the {world} world and the {objective} objective: using the paper "
                "world's (trained on the paper objective); build one for them: see docs/learned.md",
                ObjectiveMismatchWarning,
                stacklevel=3,
            )
            return shared_model(default_model_path())
        model = shared_model(path)
        check_objective(model.objective, objective)
        return model

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Propose, simulate the best, correct, repeat until solved or the budget is spent, or until
        ``fallback_after`` samples and then CEM (see :class:`Refiner`)."""
        with torch_threads(self.config.torch_threads):
            handed_over = self._search(session, rng)
        if handed_over:
            CEMRefiner(CEMConfig(early_stop=self.config.early_stop)).search(session, rng, log)

    def _search(self, session: RefinementSession, rng: np.random.Generator) -> bool:
        """The network's search of :meth:`search`, under its thread setting; True where it stopped to hand the
        rest of the budget over (``fallback_after``), False where it met the stop rule."""
        from grasprefine.learning.crop import grasp_crops, opening_m

        config, sim = self.config, session.simulator
        model = self.model_for(sim.config.world, session.objective.name)
        depth = sim.sensed_depth(session.seed)  # what the labeller saw: the world's sensor, if it models one
        check_physics(model.settings_digest, sim.config.digest)
        lattice = session.lattice()
        start = np.array(session.start.as_tuple())
        mean, std = start.copy(), np.array(config.initial_std)
        kernel = np.asarray(config.kernel)
        earlier = [evaluation.result for evaluation in session.history]  # the start, at least
        simulated = np.array([result.rect.as_tuple() for result in earlier]).reshape(-1, 4)
        predicted, _ = model.net.predict(
            grasp_crops(depth, [result.rect for result in earlier], sim.camera, model.net.crop),
            np.array([opening_m(result.rect, sim.camera) for result in earlier]),
        )
        residuals = np.array([_success_rate(result) for result in earlier]) - predicted
        while not (config.early_stop and session.solved):
            if (
                config.fallback_after is not None
                and not session.solved
                and session.trials_used >= config.fallback_after
            ):
                return True
            rects = self._propose(lattice, start, mean, std, rng)
            vectors = np.array([r.as_tuple() for r in rects])
            crops = grasp_crops(depth, rects, sim.camera, model.net.crop)
            openings = np.array([opening_m(r, sim.camera) for r in rects])
            probability, score = model.net.predict(crops, openings)
            distances = _distances(vectors, simulated, kernel)
            corrected = np.clip(probability + np.exp(-0.5 * distances**2) @ residuals, 0.0, 1.0)
            ranking = corrected + config.score_weight * score
            chosen = _pick(ranking, vectors, distances.min(axis=1, initial=np.inf), kernel, config)
            if not chosen:  # every proposal is next to a simulated grasp: widen the search
                std = np.maximum(std * 2.0, config.min_std)
                continue
            evaluations = session.evaluate_batch([rects[i] for i in chosen], confirm=config.confirm)
            for i, evaluation in zip(chosen, evaluations, strict=True):
                simulated = np.vstack([simulated, vectors[i]])
                residuals = np.append(residuals, _success_rate(evaluation.result) - probability[i])
            mean, std = self._refit(vectors, ranking, mean, std)
        return False

    def _propose(
        self, lattice: GraspLattice, start: np.ndarray, mean: np.ndarray, std: np.ndarray, rng: np.random.Generator
    ) -> list[GraspRect]:
        """Distinct lattice grasps: half around ``mean`` (Gaussian), half uniform around ``start``."""
        config = self.config
        gaussian = config.proposals // 2
        samples = np.vstack(
            [
                mean + std * rng.standard_normal((gaussian, 4)),
                start + np.asarray(config.offset) * rng.uniform(-1.0, 1.0, (config.proposals - gaussian, 4)),
            ]
        )
        delta = samples - start
        delta[:, 2] = (delta[:, 2] + 90.0) % 180.0 - 90.0
        states = {tuple(lattice.clip(np.round(d / STEP)).tolist()) for d in delta}
        return [lattice.rect(np.array(state)) for state in sorted(states)]

    def _refit(
        self, vectors: np.ndarray, ranking: np.ndarray, mean: np.ndarray, std: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The Gaussian moved towards the best-ranked proposals (θ unwrapped around the current mean)."""
        config = self.config
        elites = vectors[np.argsort(-ranking)[: max(2, round(config.elite_fraction * len(vectors)))]].copy()
        elites[:, 2] = mean[2] + np.array([wrap_angle_deg(t - mean[2]) for t in elites[:, 2]])
        mean = config.smoothing * elites.mean(axis=0) + (1 - config.smoothing) * mean
        std = np.maximum(config.smoothing * elites.std(axis=0) + (1 - config.smoothing) * std, config.min_std)
        return mean, std


def _success_rate(result: GraspResult) -> float:
    """Fraction of a grasp's trials that succeeded."""
    return float(np.mean([t.success for t in result.trials]))


def _distances(a: np.ndarray, b: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Kernel-scaled distances between grasps ``a`` (n, 4) and ``b`` (m, 4), θ differences wrapped; (n, m)."""
    delta = a[:, None, :] - b[None, :, :]
    delta[..., 2] = (delta[..., 2] + 90.0) % 180.0 - 90.0
    return np.sqrt(((delta / kernel) ** 2).sum(axis=-1))


def _pick(
    ranking: np.ndarray, vectors: np.ndarray, nearest: np.ndarray, kernel: np.ndarray, config: LearnedConfig
) -> list[int]:
    """Up to ``per_iteration`` best-ranked proposals, each at least ``min_separation`` from every simulated
    grasp and from each other."""
    chosen: list[int] = []
    for i in np.argsort(-ranking):
        if nearest[i] < config.min_separation:
            continue
        if chosen and _distances(vectors[[i]], vectors[chosen], kernel).min() < config.min_separation:
            continue
        chosen.append(int(i))
        if len(chosen) == config.per_iteration:
            break
    return chosen


def check_objective(model_objective: str, session_objective: str) -> None:
    """Warn (:class:`ObjectiveMismatchWarning`) when a model that learned one objective serves a search for another."""
    if model_objective != session_objective:
        warnings.warn(
            f"the refiner's model learned the {model_objective} objective, this search is for the {session_objective} "
            "objective: its probabilities are not what the search needs (train one: see docs/learned.md)",
            ObjectiveMismatchWarning,
            stacklevel=4,
        )


def check_physics(model_digest: str, session_digest: str) -> None:
    """Warn (:class:`PhysicsMismatchWarning`) when a model meets simulator settings it was not trained under."""
    if model_digest != session_digest:
        warnings.warn(
            f"the refiner's model was trained under simulator settings {model_digest}, this simulator's are "
            f"{session_digest}: its predictions may not hold (retrain: see docs/learned.md)",
            PhysicsMismatchWarning,
            stacklevel=3,
        )
