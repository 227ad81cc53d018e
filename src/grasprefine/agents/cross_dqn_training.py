"""Training the cross-object DQN: Algorithm 1's learning over episodes on many training objects.

Each episode is the paper's: a start grasp ``s_init``, up to ``max_steps`` ε-greedy Table I moves, each new
grasp judged by the training objective with its mean score (paper eq. 1) as the reward, terminated when a grasp
meets that objective's stop rule. The training objective is the robust one, made cheaper for training
(:func:`training_robust`: decisions from 5 samples on, at most 20, no confirmation, no centre phase): a grasp
that fails costs ≈ 5 samples and a good one 20, against 10 and 35–70 at test. At 20 samples no estimate can be
a confident success, so training episodes always run their ``max_steps`` and the network learns the discounted
return of the robust score. ``robust=None`` trains on the paper's N trials instead (N = 3), whose stop rule
most perturbed candidates in the realistic world pass at once (``docs/learned.md``).

Episodes run on the training objects in turn (the recipe: urdfs 0–149; the test objects urdfs 800–999 and every
mesh never enter), ``starts_per_object`` per visit, in ``workers`` processes. Start grasps are the object's
labeller candidates, drawn alternately from those that fail their N trials and those that pass (where there are
both), each with probability ``perturbed_fraction`` moved uniformly within ± ``perturbation``: the starts a
refiner meets are candidates, and the moves back from a perturbed one are what the network must learn.

The learner (:class:`~grasprefine.agents.q_learning.DQNLearner`: replay buffer, Adam on the TD error, target
network) lives in this process. A worker plays its episodes with a copy of the Q-network as it stood when the
job was sent; its transitions enter the buffer in the order the jobs were sent, followed by one gradient step
per transition, so a run is the same for the same seed and number of workers whatever the processes' speed.
The crop encoder and the verdict (the shipped grasp-quality network of the world) stay frozen; only the Q-head
learns.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium.wrappers import TimeLimit

from grasprefine.agents.dqn import DQNConfig
from grasprefine.agents.q_learning import DQNLearner, QNetwork, epsilon_after, epsilon_greedy
from grasprefine.agents.q_model import FeatureObservation, SavedQModel, feature_size
from grasprefine.agents.threads import torch_threads
from grasprefine.datasets import sha256
from grasprefine.envs import GraspRefineEnv
from grasprefine.evaluation import evaluate_object
from grasprefine.learning.model import load_model, shared_model
from grasprefine.logs import above_bars, spawn_pool
from grasprefine.objectives import STOP_SCORE, TRIALS, Objective, PaperObjective, make_objective
from grasprefine.objectives.robust import RobustConfig
from grasprefine.objects import object_seed
from grasprefine.refinement import MIN_WIDTH_PX, RefinementSession
from grasprefine.sim import SimConfig
from grasprefine.types import GraspRect, wrap_angle_deg


def training_settings() -> DQNConfig:
    """Algorithm 1's learner settings for training across objects: ε from 1.0 decaying per step by 0.9997 to
    0.1 (≈ 7,700 steps), Adam at 1e-3, a 50,000-transition buffer, the target synced every 4 episodes; the
    paper's γ 0.9, batch 32 and Q-head widths."""
    return DQNConfig(
        learning_rate=1e-3, epsilon_decay=0.9997, epsilon_min=0.1, buffer_size=50_000, target_sync_episodes=4
    )


def training_robust() -> RobustConfig:
    """The robust objective's settings while training: decisions from 5 samples (a clear miss costs 5, not
    10), 20 at most (a good grasp costs 20, not 35–70), no confirmation and no centre phase."""
    return RobustConfig(min_samples=5, max_samples=20, confirm=False, centre_budget=0)


@dataclass(frozen=True)
class CrossDQNTrainConfig:
    """Settings of :func:`train_cross_dqn`.

    Attributes:
        episodes: episodes in all.
        starts_per_object: episodes per visit of an object (one process, one simulator).
        max_steps: T, moves per episode.
        trials: N, trials per grasp of the paper objective (the reward's where ``robust`` is None, and the
            trials that tell a start's candidates that fail from those that succeed).
        robust: the robust objective's settings of the training episodes (:func:`training_robust`); None: the
            paper objective's N trials.
        perturbation: half-widths of a start's move from its candidate (x px, y px, θ deg, w px).
        perturbed_fraction: probability that a start is moved from its candidate.
        learner: the learner's settings (:func:`training_settings`).
    """

    episodes: int = 300
    starts_per_object: int = 2
    max_steps: int = 20
    trials: int = TRIALS
    robust: RobustConfig | None = field(default_factory=training_robust)
    perturbation: tuple[float, float, float, float] = (6.0, 6.0, 16.0, 6.0)
    perturbed_fraction: float = 0.7
    learner: DQNConfig = field(default_factory=training_settings)

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.starts_per_object < 1 or self.max_steps < 1 or self.trials < 1:
            raise ValueError(f"episodes, starts per object, steps and trials must be at least 1, got {self}")

    def objective(self) -> Objective:
        """The objective of the training episodes."""
        if self.robust is None:
            return PaperObjective(self.trials, STOP_SCORE)
        return make_objective("robust", self.robust)


@dataclass(frozen=True)
class EpisodeJob:
    """One worker's task: ``starts`` episodes on one object with the Q-network's weights as sent."""

    object: str
    index: int
    seed: int
    epsilon: float
    q_state: dict[str, torch.Tensor]
    quality_model: str
    sim_config: SimConfig
    config: CrossDQNTrainConfig


@dataclass(frozen=True)
class EpisodeRecord:
    """What a job's episodes gave: their transitions ``(s, a, r, s', terminal)`` and one line per episode."""

    object: str
    transitions: list[tuple[np.ndarray, int, float, np.ndarray, bool]]
    episodes: list[dict[str, Any]]
    reason: str = ""


def train_cross_dqn(
    objects: Sequence[str],
    quality_model: Path,
    sim_config: SimConfig | None = None,
    config: CrossDQNTrainConfig | None = None,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    init: SavedQModel | None = None,
) -> SavedQModel:
    """Train a cross-object DQN on episodes over ``objects`` (see the module docstring); returns the model.

    ``quality_model`` is the grasp-quality network whose encoder and verdict the Q-network reads (the shipped
    one of the world). Objects without candidates, or that fail to load, are skipped and listed in the record.
    ``init`` continues the training of a model (its Q-head, its ε schedule where it stopped, its record): it
    must have been trained under ``sim_config``. The replay buffer starts empty.
    """
    from tqdm import tqdm

    config = config or CrossDQNTrainConfig()
    sim_config = sim_config or SimConfig()
    quality = load_model(quality_model)
    quality_digest = sha256(Path(quality_model))[:16]
    earlier = {} if init is None else init.training
    if init is not None and init.settings_digest != sim_config.digest:
        raise ValueError(f"the model to continue was trained under settings {init.settings_digest}, not these")
    if init is not None and earlier.get("quality_model") != quality_digest:
        raise ValueError(f"the model to continue read the encoder {earlier.get('quality_model')}, not {quality_digest}")
    with torch.random.fork_rng(devices=[]):  # the caller's torch generator is left as it was
        torch.manual_seed(seed)
        q_network = QNetwork(config.learner.hidden, state_dim=feature_size(quality.net))
    if init is not None:
        q_network.load_state_dict(init.q_network.state_dict())
    learner = DQNLearner(config.learner, q_network)
    rng = np.random.default_rng(seed)
    jobs = _jobs(objects, seed)
    episodes: list[dict[str, Any]] = []
    skipped: dict[str, str] = dict(earlier.get("skipped", {}))
    losses: list[float] = []
    steps, empty_visits = int(earlier.get("transitions", 0)), 0
    bar = tqdm(total=config.episodes, desc="cross-dqn", unit="episode", disable=not progress, file=sys.stderr)
    with _pool(workers) as pool, bar, above_bars():
        pending: deque[Future] = deque()

        def send() -> None:
            spec, index = next(jobs)
            weights = {k: v.detach().clone() for k, v in learner.q_network.state_dict().items()}
            epsilon = epsilon_after(config.learner, steps)
            job = EpisodeJob(spec, index, seed, epsilon, weights, str(quality_model), sim_config, config)
            pending.append(pool.submit(_play, job) if pool else _done(_play(job)))

        def needed() -> bool:  # do the episodes played and in flight fall short of the total?
            return len(episodes) + len(pending) * config.starts_per_object < config.episodes

        while len(pending) < max(workers, 1) and needed():
            send()
        while pending:
            record: EpisodeRecord = pending.popleft().result()
            if record.reason:
                skipped[record.object] = record.reason
            empty_visits = 0 if record.episodes else empty_visits + 1
            if empty_visits > len(objects):
                raise ValueError(f"no object of {len(objects)} has candidates to train on: {skipped}")
            for transition in record.transitions:
                learner.buffer.add(*transition)
                steps += 1
                if learner.ready:
                    losses.append(learner.learn(learner.buffer.sample(config.learner.batch_size, rng)))
            for episode in record.episodes:
                episodes.append({**episode, "td_loss": float(np.mean(losses[-50:])) if losses else None})
                if len(episodes) % config.learner.target_sync_episodes == 0:
                    learner.sync_target()
                bar.update()
            if record.episodes:
                bar.set_postfix_str(_summary(episodes[-50:]))
            if needed():
                send()
    episodes = [*earlier.get("history", []), *episodes]
    training = {
        "seed": seed,
        "objects": len(dict.fromkeys(e["object"] for e in episodes)),
        "object_range": _range_of([*earlier.get("object_range", []), *objects]),
        "episodes": len(episodes),
        "transitions": steps,
        "skipped": skipped,
        "config": json.loads(json.dumps(dataclasses.asdict(config))),  # tuples as lists, as torch.load reads them
        "quality_model": quality_digest,
        "objective": config.objective().name,
        "history": episodes,
    }
    return SavedQModel(quality.net, learner.q_network, sim_config.digest, sim_config.to_dict(), training)


def _range_of(specs: Sequence[str]) -> list[str]:
    """The first and last ``urdfs:N`` of ``specs`` by index (the specifications themselves otherwise)."""
    if not specs:
        return []
    if all(spec.startswith("urdfs:") for spec in specs):
        ordered = sorted(specs, key=lambda spec: int(spec.split(":")[1]))
        return [ordered[0], ordered[-1]]
    return [specs[0], specs[-1]]


def _summary(episodes: list[dict[str, Any]]) -> str:
    solved = sum(e["terminated"] for e in episodes)
    return f"solved {solved}/{len(episodes)}, mean return {np.mean([e['mean_reward'] for e in episodes]):+.2f}"


def _jobs(objects: Sequence[str], seed: int):
    """(object, visit) pairs without end: the objects in a seeded order, again and again."""
    order = np.random.default_rng(seed).permutation(len(objects))
    visit = 0
    while True:
        yield objects[order[visit % len(objects)]], visit
        visit += 1


def _done(record: EpisodeRecord) -> Future:
    """A future that holds its result already (the single-process path)."""
    future: Future = Future()
    future.set_result(record)
    return future


def _pool(workers: int):
    if workers <= 1:
        from contextlib import nullcontext

        return nullcontext(None)
    return spawn_pool(workers)


def _play(job: EpisodeJob) -> EpisodeRecord:
    """Run one job's episodes (in a worker process, or in this one with one worker; see :class:`EpisodeJob`)."""
    with torch_threads(1):
        return _play_episodes(job)


def _play_episodes(job: EpisodeJob) -> EpisodeRecord:
    """:func:`_play` under its thread setting."""
    quality_net = shared_model(Path(job.quality_model)).net
    config = job.config
    evaluation, sim, _ = evaluate_object(job.object, config.trials, sim_config=job.sim_config, workers=1)
    if sim is None or not evaluation.candidates:
        if sim is not None:
            sim.close()
        return EpisodeRecord(job.object, [], [], evaluation.reason or "no candidates")
    rng = np.random.default_rng([job.seed, object_seed(job.object), job.index])
    q_network = QNetwork(config.learner.hidden, state_dim=feature_size(quality_net))
    q_network.load_state_dict(job.q_state)
    failed = [c.rect for c, r in zip(evaluation.candidates, evaluation.results, strict=True) if not r.success]
    others = [c.rect for c, r in zip(evaluation.candidates, evaluation.results, strict=True) if r.success]
    transitions, episodes = [], []
    try:
        for k in range(config.starts_per_object):
            pool = failed if failed and (k % 2 == 0 or not others) else others
            start = _start(pool[int(rng.integers(len(pool)))], config, rng)
            session = RefinementSession(sim, start, config.objective(), seed=0, workers=1)
            env = TimeLimit(FeatureObservation(GraspRefineEnv(session=session), quality_net), config.max_steps)
            state, _ = env.reset()
            rewards, terminated, truncated = [], False, False
            while not (terminated or truncated):
                action = epsilon_greedy(q_network, state, job.epsilon, rng)
                next_state, reward, terminated, truncated, _ = env.step(action)
                transitions.append((state, action, float(reward), next_state, bool(terminated)))
                rewards.append(float(reward))
                state = next_state
            episodes.append(
                {
                    "object": job.object,
                    "steps": len(rewards),
                    "mean_reward": float(np.mean(rewards)),
                    "terminated": bool(terminated),
                    "epsilon": job.epsilon,
                    "trials": session.trials_used,
                }
            )
    finally:
        sim.close()
    return EpisodeRecord(job.object, transitions, episodes)


def _start(rect: GraspRect, config: CrossDQNTrainConfig, rng: np.random.Generator) -> GraspRect:
    """A start grasp: ``rect``, moved uniformly within ± ``perturbation`` with probability ``perturbed_fraction``."""
    if rng.random() >= config.perturbed_fraction:
        return rect
    dx, dy, dtheta, dw = np.asarray(config.perturbation) * rng.uniform(-1.0, 1.0, 4)
    return GraspRect(rect.x + dx, rect.y + dy, wrap_angle_deg(rect.theta + dtheta), max(rect.w + dw, MIN_WIDTH_PX))
