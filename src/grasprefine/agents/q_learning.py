"""The learning half of the paper's DQN (§III-D, Algorithm 1) in PyTorch: the Q-network, the replay buffer,
the TD update and the training loop that :class:`~grasprefine.agents.dqn.DQNRefiner` runs (see that module's
docstring for the algorithm and the settings, :class:`~grasprefine.agents.dqn.DQNConfig`)."""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers import TimeLimit
from torch import nn

from grasprefine.agents.base import EpisodeLog
from grasprefine.envs import BUDGET_EXHAUSTED
from grasprefine.refinement import N_ACTIONS

if TYPE_CHECKING:
    from grasprefine.agents.dqn import DQNConfig

Batch = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
"""A minibatch ``(s, a, r, s', terminal)``: float32 (B, D), int64 (B,), float32 (B,), (B, D), (B,); D: state size."""


def epsilon_after(config: DQNConfig, decays: int) -> float:
    """ε after ``decays`` decays (steps or episodes, per ``epsilon_schedule``)."""
    return max(config.epsilon_min, config.epsilon_start * config.epsilon_decay**decays)


def td_target(rewards: torch.Tensor, next_q_max: torch.Tensor, terminal: torch.Tensor, gamma: float) -> torch.Tensor:
    """``y = r + γ (1 − terminal) max_a' Q_target(s', a')``: no bootstrap past a terminal state."""
    return rewards + gamma * (1.0 - terminal) * next_q_max


def epsilon_greedy(q_network: nn.Module, state: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """A uniformly random action with probability ε, else the one of highest value under ``q_network``."""
    if rng.random() < epsilon:
        return int(rng.integers(N_ACTIONS))
    with torch.no_grad():
        return int(q_network(torch.from_numpy(state)[None]).argmax())


class QNetwork(nn.Module):
    """MLP from the grasp state (the paper's 4-D one by default) to the 9 action values; hidden layers
    Linear → LayerNorm → ReLU."""

    def __init__(self, hidden: tuple[int, ...] = (256, 128, 64), state_dim: int = 4, actions: int = N_ACTIONS) -> None:
        super().__init__()
        self.state_dim = state_dim
        self.hidden = hidden
        layers: list[nn.Module] = []
        width = state_dim
        for size in hidden:
            layers += [nn.Linear(width, size), nn.LayerNorm(size), nn.ReLU()]
            width = size
        layers.append(nn.Linear(width, actions))
        self.layers = nn.Sequential(*layers)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        """Action values, shape (batch, 9)."""
        return self.layers(state)


class ReplayBuffer:
    """Fixed-capacity ring buffer of transitions ``(s, a, r, s', terminal)``."""

    def __init__(self, capacity: int, state_dim: int = 4) -> None:
        self.capacity = capacity
        self.states = np.zeros((capacity, state_dim), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.next_states = np.zeros((capacity, state_dim), dtype=np.float32)
        self.terminals = np.zeros(capacity, dtype=np.float32)
        self._next = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, state: np.ndarray, action: int, reward: float, next_state: np.ndarray, terminal: bool) -> None:
        """Store one transition, overwriting the oldest when full."""
        i = self._next
        self.states[i], self.actions[i], self.rewards[i] = state, action, reward
        self.next_states[i], self.terminals[i] = next_state, float(terminal)
        self._next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A uniform minibatch (with replacement) as tensors ``(s, a, r, s', terminal)``."""
        index = rng.integers(0, self.size, size=batch_size)
        return (
            torch.from_numpy(self.states[index]),
            torch.from_numpy(self.actions[index]),
            torch.from_numpy(self.rewards[index]),
            torch.from_numpy(self.next_states[index]),
            torch.from_numpy(self.terminals[index]),
        )


class DQNLearner:
    """The learning half of the DQN: the Q-network, its target copy, Adam and the replay buffer."""

    def __init__(self, config: DQNConfig, q_network: QNetwork) -> None:
        self.config = config
        self.q_network = q_network
        self.target_network = copy.deepcopy(q_network)
        self.optimizer = torch.optim.Adam(q_network.parameters(), lr=config.learning_rate)
        self.buffer = ReplayBuffer(config.buffer_size, q_network.state_dim)

    def act(self, state: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
        """A uniformly random action with probability ε, else the greedy one (:func:`epsilon_greedy`)."""
        return epsilon_greedy(self.q_network, state, epsilon, rng)

    @property
    def ready(self) -> bool:
        """Whether the buffer holds enough transitions to learn."""
        return len(self.buffer) >= max(self.config.learning_starts, self.config.batch_size)

    def targets(self, batch: Batch) -> torch.Tensor:
        """The TD targets of ``batch`` from the target network (no gradient)."""
        _, _, rewards, next_states, terminals = batch
        with torch.no_grad():
            next_q_max = self.target_network(next_states).max(dim=1).values
        return td_target(rewards, next_q_max, terminals, self.config.gamma)

    def loss(self, batch: Batch) -> torch.Tensor:
        """Mean squared TD error of ``batch``."""
        states, actions = batch[0], batch[1]
        predicted = self.q_network(states).gather(1, actions[:, None]).squeeze(1)
        return nn.functional.mse_loss(predicted, self.targets(batch))

    def learn(self, batch: Batch) -> float:
        """One Adam step on ``batch``; returns its TD loss before the step."""
        loss = self.loss(batch)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return loss.item()

    def sync_target(self) -> None:
        """Copy the Q-network's weights into the target network."""
        self.target_network.load_state_dict(self.q_network.state_dict())


def train(env: gym.Env, learner: DQNLearner, rng: np.random.Generator, log: EpisodeLog) -> None:
    """Algorithm 1: up to E episodes of up to T ε-greedy steps from ``env.reset()``, learning after each step.

    ``env`` is wrapped in ``TimeLimit(env, max_steps)``. An episode ends when the environment terminates (stored
    as terminal) or truncates it (not terminal): after T steps, or earlier if ``env`` truncates it itself; a
    truncation because the budget is spent (``info[BUDGET_EXHAUSTED]``) ends training, and that move, which
    was not made, is not stored. With ``early_stop``, training ends after the first terminated episode.
    """
    config = learner.config
    env = TimeLimit(env, config.max_steps)
    decays = 0
    for episode in range(1, config.episodes + 1):
        state, _ = env.reset()
        epsilon = epsilon_after(config, decays)
        rewards, losses, terminated, truncated = [], [], False, False
        while not (terminated or truncated):
            action = learner.act(state, epsilon_after(config, decays), rng)
            next_state, reward, terminated, truncated, info = env.step(action)
            if info.get(BUDGET_EXHAUSTED, False):
                return
            learner.buffer.add(state, action, reward, next_state, terminated)
            rewards.append(reward)
            state = next_state
            if learner.ready:
                losses.append(learner.learn(learner.buffer.sample(config.batch_size, rng)))
            if config.epsilon_schedule == "step":
                decays += 1
        if config.epsilon_schedule == "episode":
            decays += 1
        if episode % config.target_sync_episodes == 0:
            learner.sync_target()
        log.end_episode(float(np.mean(rewards)))
        log.td_losses.append(float(np.mean(losses)) if losses else None)
        log.epsilons.append(epsilon)
        if config.early_stop and terminated:
            return
