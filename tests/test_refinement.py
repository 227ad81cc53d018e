"""Refinement: the environment, the cache and budget, the DQN's parts, and every refiner on a failed grasp."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from grasprefine.agents import DEFAULT_BUDGET, REFINERS, DQNConfig, make_refiner, run_refiner
from grasprefine.agents.dqn import QNetwork, ReplayBuffer, epsilon_after, td_target
from grasprefine.cli import app
from grasprefine.envs import DEFAULT_OBJECT, DEFAULT_START, ENV_ID, GraspRefineEnv
from grasprefine.refinement import (
    ACTION_DELTAS,
    STEP,
    BudgetExhaustedError,
    GraspLattice,
    RefinementSession,
    ResultCache,
)
from grasprefine.refinement.cache import cache_key
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect


@pytest.fixture(scope="module")
def bar() -> GraspSimulator:
    return GraspSimulator(DEFAULT_OBJECT)


def test_actions_are_the_papers_table_one():
    table = [
        (+1, 0, 0, 0),
        (-1, 0, 0, 0),
        (0, +1, 0, 0),
        (0, -1, 0, 0),
        (0, 0, +2, 0),
        (0, 0, -2, 0),
        (0, 0, 0, +2),
        (0, 0, 0, -2),
        (0, 0, 0, 0),
    ]
    assert (ACTION_DELTAS * STEP).tolist() == [list(map(float, row)) for row in table]


def test_states_are_clipped_to_the_image_and_the_opening():
    lattice = GraspLattice(GraspRect(1.0, 478.5, 0.0, 10.0), (640, 480), min_width_px=6.0, max_width_px=14.0)
    state = np.zeros(4, dtype=np.int64)
    for action in (1, 1, 2, 2, 7, 7, 7):  # x−, x−, y+, y+, w−, w−, w−
        state = lattice.step(state, action)
    rect = lattice.rect(state)
    assert rect.x == 0.0 and rect.y == 479.5 and rect.w == 6.0
    for _ in range(10):
        state = lattice.step(state, 6)
    assert lattice.rect(state).w == 14.0
    turned = state.copy()
    for _ in range(90):  # 90 × 2° = a half turn: the same closing axis
        turned = lattice.step(turned, 4)
    assert lattice.rect(turned) == lattice.rect(state)


def test_environment_passes_gymnasium_checks():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, trials=1)
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 120
    assert env.action_space.n == 9


def test_environment_defaults_start_from_a_failing_grasp(bar):
    env = GraspRefineEnv(simulator=bar)
    observation, info = env.reset(seed=0)
    assert observation.tolist() == [0.0, 0.0, 0.0, 0.0] and info["rect"] == list(DEFAULT_START.as_tuple())
    assert not env.session.evaluate(DEFAULT_START).result.success


def test_raw_observation_is_the_rectangle(bar):
    from grasprefine.envs import EnvConfig

    env = GraspRefineEnv(simulator=bar, config=EnvConfig(observation="raw"), trials=1)
    env.reset()
    observation, reward, _, truncated, info = env.step(0)
    assert observation.tolist() == pytest.approx([321.0, 255.0, 60.0, 40.0])
    assert -1.0 <= reward <= 1.0 and not truncated
    assert len(info["outcomes"]) == 1 and info["rect"] == [321.0, 255.0, 60.0, 40.0]


def test_environment_is_deterministic_by_seed(bar):
    actions = [2, 2, 4, 6, 3, 8, 0, 5]

    def rollout(seed):
        env = GraspRefineEnv(simulator=bar, seed=seed)
        env.reset(seed=0)
        return [(o.tolist(), r, info["outcomes"]) for o, r, _, _, info in (env.step(a) for a in actions)]

    assert rollout(3) == rollout(3)
    assert [r for _, r, _ in rollout(3)] != [r for _, r, _ in rollout(4)]


def test_environment_works_with_stable_baselines3():
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID, trials=1)
    check_env(env.unwrapped, warn=False)
    model = DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, train_freq=4, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert env.unwrapped.session.evaluations >= 300
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert 0 <= int(action) < 9


def test_cached_answer_equals_a_fresh_simulation(bar, tmp_path):
    rect = GraspRect(320.0, 242.0, 84.0, 50.0)
    path = tmp_path / "cache.sqlite"
    session = RefinementSession(bar, DEFAULT_START, cache=ResultCache(path))
    first = session.evaluate(rect)
    again = session.evaluate(rect)
    assert not first.cached and again.cached and again.result == first.result
    assert session.trials_used == 3 and session.cache_hits == 1
    fresh = GraspSimulator(DEFAULT_OBJECT).evaluate(rect, trials=3, seed=0, force=True)
    assert fresh == first.result
    reopened = ResultCache(path)
    key = cache_key(bar.name, rect, 3, 0, 0, bar.config.digest)
    assert reopened.get(key) == fresh and reopened.hits == 1


def test_budget_counts_simulated_trials_and_cache_hits_are_free(bar):
    session = RefinementSession(bar, DEFAULT_START, budget=6)
    a, b, c = GraspRect(320, 250, 70, 44), GraspRect(320, 248, 72, 44), GraspRect(320, 246, 74, 44)
    session.evaluate(a)
    session.evaluate(b)
    session.evaluate(a)
    assert session.trials_used == 6 and session.evaluations == 3 and session.remaining == 0
    with pytest.raises(BudgetExhaustedError):
        session.evaluate(c)
    assert session.evaluate(b).cached


def test_td_target_does_not_bootstrap_past_terminal_states():
    rewards = torch.tensor([0.5, -1.0, 0.9])
    next_q = torch.tensor([2.0, 1.0, 3.0])
    terminal = torch.tensor([0.0, 0.0, 1.0])
    assert td_target(rewards, next_q, terminal, 0.9).tolist() == pytest.approx([0.5 + 1.8, -1.0 + 0.9, 0.9])


def test_epsilon_schedule():
    config = DQNConfig()
    assert epsilon_after(config, 0) == 1.0
    assert epsilon_after(config, 1000) == pytest.approx(0.999**1000)
    assert epsilon_after(config, 3000) == pytest.approx(0.0497, abs=1e-3)  # 25 × 120 steps, decay per step
    assert epsilon_after(config, 10_000) == 0.01  # the floor
    assert epsilon_after(DQNConfig(epsilon_schedule="episode"), 25) == pytest.approx(0.999**25)
    with pytest.raises(ValueError, match="epsilon_schedule"):
        DQNConfig(epsilon_schedule="sometimes")


def test_replay_buffer_wraps_and_samples_reproducibly():
    buffer = ReplayBuffer(capacity=5)
    for i in range(7):
        buffer.add(np.full(4, i, np.float32), i % 9, float(i), np.full(4, i + 1, np.float32), i == 6)
    assert len(buffer) == 5
    assert sorted(buffer.rewards.tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]  # the two oldest overwritten
    first = buffer.sample(8, np.random.default_rng(1))
    second = buffer.sample(8, np.random.default_rng(1))
    assert all(torch.equal(x, y) for x, y in zip(first, second, strict=True))
    states, actions, rewards, next_states, terminals = first
    assert states.shape == (8, 4) and actions.dtype == torch.int64
    assert torch.equal(next_states[:, 0], states[:, 0] + 1)
    assert torch.equal(terminals, (rewards == 6.0).float())


def test_q_network_has_the_papers_architecture():
    network = QNetwork()
    linear = [m for m in network.modules() if isinstance(m, torch.nn.Linear)]
    norms = [m for m in network.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert [(m.in_features, m.out_features) for m in linear] == [(4, 256), (256, 128), (128, 64), (64, 9)]
    assert [m.normalized_shape[0] for m in norms] == [256, 128, 64]


def test_dqn_is_reproducible_by_seed(bar):
    config = DQNConfig(episodes=2, max_steps=15)

    def run(seed):
        session = RefinementSession(bar, DEFAULT_START, budget=DEFAULT_BUDGET)
        result = run_refiner(make_refiner("dqn", config), session, seed=seed).to_dict()
        result.pop("wall_s")
        return result

    assert run(1) == run(1)
    assert len(run(1)["episode_rewards"]) == 2


@pytest.mark.parametrize("name", sorted(REFINERS))
def test_every_refiner_rescues_the_failed_bar_grasp(bar, name):
    # Start 15 px off the bar's centre line and 30° off perpendicular: it fails.
    session = RefinementSession(bar, DEFAULT_START, budget=DEFAULT_BUDGET)
    result = run_refiner(make_refiner(name), session, seed=0)
    assert not result.start_result.success
    assert result.best_result.success and result.verified_success
    assert result.trials_used <= DEFAULT_BUDGET
    assert result.trials_to_first_success is not None and result.trials_to_first_success <= result.trials_used
    assert result.verification.trials[0].seed == 0 and result.verification != result.best_result  # fresh trials


def test_refine_cli_prints_json_and_draws_the_figure(tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "refine",
            DEFAULT_OBJECT,
            "--rect",
            "320",
            "255",
            "60",
            "40",
            "--refiner",
            "cem",
            "--json",
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    for key in (
        "start",
        "best",
        "verified_success",
        "trials_used",
        "trials_to_first_success",
        "episode_rewards",
        "cache_hits",
    ):
        assert key in payload
    assert payload["verified_success"] is True and math.isfinite(payload["best_score"])
    assert (tmp_path / "refinement.png").stat().st_size > 10_000


def test_unknown_refiner_is_refused():
    with pytest.raises(ValueError, match="unknown refiner"):
        make_refiner("genetic")
