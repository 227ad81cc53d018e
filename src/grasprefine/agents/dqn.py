"""The paper's per-object DQN refiner (§III-D, Algorithm 1), readable top to bottom.

A Q-network (MLP 256-128-64, each layer Linear → LayerNorm → ReLU) maps the grasp, relative to ``s_init``, to
the values of the 9 moves of Table I. Each of 25 episodes starts at ``s_init`` and takes up to 120 ε-greedy
moves; every new grasp is simulated N times and its mean score is the reward. Transitions go to a replay
buffer; after each move one Adam step on a minibatch of 32 minimises the MSE to
``y = r + γ (1 − terminal) max_a' Q_target(s', a')``; the target network is synced after each episode. The best
grasp over all steps is kept by the session.

Two points the paper leaves open, as settings:

* ε decay: the text decays ε by 0.999 *per step*, Algorithm 1 *per episode*. Per episode, ε would still be
  0.975 after 25 episodes, i.e. a random walk; per step it reaches ≈ 0.05 after 3000 steps, so the agent does
  exploit what it learnt. Default: ``"step"``.
* stopping: the paper breaks an episode when "r = 1"; a continuous score never equals 1, so an episode ends
  when the grasp succeeds in all trials with mean score ≥ ``stop_score`` (the session's rule). With
  ``early_stop`` (default) the whole refinement then ends, as soon as a grasp is refined; set it to False to
  train all 25 episodes as the paper does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import nn

from grasprefine.envs import EnvConfig, GraspRefineEnv
from grasprefine.refinement import RefinementSession


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of the paper's DQN (defaults are the paper's values).

    Attributes:
        episodes: E, episodes per object.
        max_steps: T, steps per episode.
        hidden: widths of the hidden layers.
        learning_rate: Adam's learning rate.
        gamma: discount factor γ.
        epsilon_start: initial exploration rate.
        epsilon_decay: multiplicative decay of ε.
        epsilon_min: floor of ε.
        epsilon_schedule: ``step`` (decay after every step) or ``episode`` (after every episode).
        batch_size: minibatch size.
        buffer_size: replay buffer capacity, transitions.
        learning_starts: transitions in the buffer before the first gradient step.
        early_stop: end the refinement once a grasp meets the session's stop rule.
        torch_threads: CPU threads for the network (1: the network is tiny; keeps runs reproducible).
    """

    episodes: int = 25
    max_steps: int = 120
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
    early_stop: bool = True
    torch_threads: int = 1

    def __post_init__(self) -> None:
        if self.epsilon_schedule not in ("step", "episode"):
            raise ValueError(f"epsilon_schedule must be 'step' or 'episode', got {self.epsilon_schedule!r}")


def epsilon_after(config: DQNConfig, decays: int) -> float:
    """ε after ``decays`` decays (steps or episodes, per ``epsilon_schedule``)."""
    return max(config.epsilon_min, config.epsilon_start * config.epsilon_decay**decays)


def td_target(rewards: torch.Tensor, next_q_max: torch.Tensor, terminal: torch.Tensor, gamma: float) -> torch.Tensor:
    """``y = r + γ (1 − terminal) max_a' Q_target(s', a')``: no bootstrap past a terminal state."""
    return rewards + gamma * (1.0 - terminal) * next_q_max


class QNetwork(nn.Module):
    """MLP from the 4-D grasp state to the 9 action values; hidden layers Linear → LayerNorm → ReLU."""

    def __init__(self, hidden: tuple[int, ...] = (256, 128, 64), state_dim: int = 4, actions: int = 9) -> None:
        super().__init__()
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

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """A uniform minibatch (with replacement) as tensors ``(s, a, r, s', terminal)``."""
        index = rng.integers(0, self.size, size=batch_size)
        return (
            torch.from_numpy(self.states[index]),
            torch.from_numpy(self.actions[index]),
            torch.from_numpy(self.rewards[index]),
            torch.from_numpy(self.next_states[index]),
            torch.from_numpy(self.terminals[index]),
        )


class DQNRefiner:
    """The paper's Algorithm 1 as a refiner (see the module docstring)."""

    name: ClassVar[str] = "dqn"

    def __init__(self, config: DQNConfig | None = None) -> None:
        self.config = config or DQNConfig()

    @property
    def stops_early(self) -> bool:
        """Whether the search ends at the first grasp meeting the session's stop rule."""
        return self.config.early_stop

    def search(self, session: RefinementSession, rng: np.random.Generator, episode_rewards: list[float]) -> None:
        """Train on ``session``'s object for up to E episodes of T steps (see :class:`Refiner`)."""
        config = self.config
        previous_threads = torch.get_num_threads()
        torch.set_num_threads(config.torch_threads)
        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(rng.integers(2**31)))
                q_network = QNetwork(config.hidden)
            self._train(session, rng, q_network, episode_rewards)
        finally:
            torch.set_num_threads(previous_threads)

    def _train(
        self, session: RefinementSession, rng: np.random.Generator, q_network: QNetwork, episode_rewards: list[float]
    ) -> None:
        config = self.config
        env = GraspRefineEnv(session=session, config=EnvConfig(observation="relative"))
        target_network = QNetwork(config.hidden)
        target_network.load_state_dict(q_network.state_dict())
        optimizer = torch.optim.Adam(q_network.parameters(), lr=config.learning_rate)
        buffer = ReplayBuffer(config.buffer_size)
        decays = 0
        for _ in range(config.episodes):
            state, _ = env.reset()
            rewards = []
            for _ in range(config.max_steps):
                epsilon = epsilon_after(config, decays)
                if rng.random() < epsilon:
                    action = int(rng.integers(9))
                else:
                    with torch.no_grad():
                        action = int(q_network(torch.from_numpy(state)[None]).argmax())
                next_state, reward, terminated, _, _ = env.step(action)
                buffer.add(state, action, reward, next_state, terminated)
                rewards.append(reward)
                state = next_state
                if len(buffer) >= max(config.learning_starts, config.batch_size):
                    self._learn(q_network, target_network, optimizer, buffer, rng)
                if config.epsilon_schedule == "step":
                    decays += 1
                if terminated:
                    break
            if config.epsilon_schedule == "episode":
                decays += 1
            target_network.load_state_dict(q_network.state_dict())
            episode_rewards.append(float(np.mean(rewards)))
            if config.early_stop and session.solved:
                return

    def _learn(
        self,
        q_network: QNetwork,
        target_network: QNetwork,
        optimizer: torch.optim.Optimizer,
        buffer: ReplayBuffer,
        rng: np.random.Generator,
    ) -> None:
        states, actions, rewards, next_states, terminals = buffer.sample(self.config.batch_size, rng)
        with torch.no_grad():
            target = td_target(rewards, target_network(next_states).max(dim=1).values, terminals, self.config.gamma)
        predicted = q_network(states).gather(1, actions[:, None]).squeeze(1)
        loss = nn.functional.mse_loss(predicted, target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
