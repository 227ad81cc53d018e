"""The paper's per-object DQN refiner (§III-D, Algorithm 1), readable top to bottom.

A Q-network (MLP 256-128-64, each layer Linear → LayerNorm → ReLU) maps the grasp, relative to ``s_init``, to
the values of the 9 moves of Table I. Each of 25 episodes starts at ``s_init`` and takes up to 120 ε-greedy
moves (a ``TimeLimit`` of ``max_steps`` truncates it); every new grasp is simulated N times and its mean score
is the reward. Transitions go to a replay buffer; after each move one Adam step on a minibatch of 32
minimises the MSE to ``y = r + γ (1 − terminal) max_a' Q_target(s', a')`` (terminal: the episode
*terminated*, a truncation still bootstraps); the target network is synced after every ``target_sync_episodes``
episodes (the paper: each). The best grasp over all steps is kept by the session. Each finished episode records
its mean reward, mean TD loss and starting ε (:class:`~grasprefine.agents.base.EpisodeLog`).

The settings and the refiner are here; the learning itself is :mod:`grasprefine.agents.q_learning` (PyTorch,
imported only when a search runs): the maths are pure functions (``td_target``, ``epsilon_after``), the
learning half is ``DQNLearner``, and ``train`` is the loop of Algorithm 1 over any environment with the Table I
actions and a 4-D observation; :class:`DQNRefiner` runs it on the session's :class:`GraspRefineEnv`. The search
ends when the environment truncates an episode because the trial budget is spent.

Two points the paper leaves open, as settings:

* ε decay: the text decays ε by 0.999 *per step*, Algorithm 1 *per episode*. Per episode, ε would still be
  0.975 after 25 episodes, i.e. a random walk; per step it reaches ≈ 0.05 after 3000 steps, so the agent does
  exploit what it learnt. Default: ``"step"``.
* stopping: the paper breaks an episode when "r = 1"; a continuous score never equals 1, so an episode ends
  when the grasp succeeds in all trials with mean score ≥ ``stop_score`` (the session's rule; under the
  ``robust`` objective a confident robust success). With
  ``early_stop`` (default) the whole refinement then ends, as soon as a grasp is refined; set it to False to
  train all 25 episodes as the paper does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from grasprefine import EPISODE_STEPS
from grasprefine.agents.base import EpisodeLog, require_counts
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.agents.threads import torch_threads
from grasprefine.envs import GraspRefineEnv
from grasprefine.refinement import RefinementSession


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of the paper's DQN (defaults are the paper's values).

    Attributes:
        episodes: E, episodes per object.
        max_steps: T, steps per episode (the ``TimeLimit`` :func:`train` wraps the environment in; the
            registration's :data:`~grasprefine.EPISODE_STEPS` by default).
        hidden: widths of the hidden layers.
        learning_rate: Adam's learning rate.
        gamma: discount factor γ.
        epsilon_start: initial exploration rate.
        epsilon_decay: multiplicative decay of ε.
        epsilon_min: floor of ε.
        epsilon_schedule: ``step`` (decay after every step) or ``episode`` (after every episode).
        batch_size: minibatch size, transitions.
        buffer_size: replay buffer capacity, transitions.
        learning_starts: transitions in the buffer before the first gradient step.
        target_sync_episodes: copy the Q-network into the target network after every this many episodes.
        early_stop: end the refinement once a grasp meets the session's stop rule.
        torch_threads: CPU threads for the network (1: the network is tiny; keeps runs reproducible).
    """

    episodes: int = 25
    max_steps: int = EPISODE_STEPS
    hidden: tuple[int, ...] = (256, 128, 64)
    learning_rate: float = 0.005
    gamma: float = 0.9
    epsilon_start: float = 1.0
    epsilon_decay: float = 0.999
    epsilon_min: float = 0.01
    epsilon_schedule: str = "step"
    batch_size: int = 32
    buffer_size: int = 10_000
    learning_starts: int = 32
    target_sync_episodes: int = 1
    early_stop: bool = True
    torch_threads: int = 1

    def __post_init__(self) -> None:
        if self.epsilon_schedule not in ("step", "episode"):
            raise ValueError(f"epsilon_schedule must be 'step' or 'episode', got {self.epsilon_schedule!r}")
        require_counts(
            self, "episodes", "max_steps", "batch_size", "buffer_size", "target_sync_episodes", "torch_threads"
        )
        if not (0 < self.learning_rate < math.inf and 0 <= self.gamma <= 1):
            raise ValueError(f"need 0 < learning_rate and 0 <= gamma <= 1, got {self.learning_rate}, {self.gamma}")
        if not 0 <= self.epsilon_min <= self.epsilon_start <= 1 or not 0 < self.epsilon_decay <= 1:
            raise ValueError(
                "need 0 <= epsilon_min <= epsilon_start <= 1 and 0 < epsilon_decay <= 1, got "
                f"{self.epsilon_min}, {self.epsilon_start}, {self.epsilon_decay}"
            )


class DQNRefiner(ConfiguredRefiner[DQNConfig]):
    """The paper's Algorithm 1 as a refiner (see the module docstring)."""

    name: ClassVar[str] = "dqn"
    config_type = DQNConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Train on ``session``'s object for up to E episodes of T steps (see :class:`Refiner`).

        A terminated episode is one whose last grasp meets the session's stop rule, so with ``early_stop``
        training ends once the session is solved.
        """
        import torch

        from grasprefine.agents.q_learning import DQNLearner, QNetwork, train

        config = self.config
        with torch_threads(config.torch_threads):
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(rng.integers(2**31)))
                q_network = QNetwork(config.hidden)
            train(GraspRefineEnv(session=session), DQNLearner(config, q_network), rng, log)
