"""The cross-object DQN: its observation is the encoder's view of the current grasp, training is seeded and
learns only the Q-head, the model file round-trips, the refiner keeps the budget, adapts a copy of the network
and says which model it uses; the shipped model was trained in its world on training objects only."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import torch

from grasprefine.agents import CrossDQNConfig, make_refiner, run_refiner
from grasprefine.agents.cross_dqn_training import CrossDQNTrainConfig, train_cross_dqn
from grasprefine.agents.dqn import DQNConfig
from grasprefine.agents.learned import ObjectiveMismatchWarning, PhysicsMismatchWarning
from grasprefine.agents.q_learning import QNetwork, epsilon_after
from grasprefine.agents.q_model import (
    EXTRA_INPUTS,
    FeatureObservation,
    feature_size,
    load_q_model,
    save_q_model,
    shipped_q_model_path,
)
from grasprefine.envs import DEFAULT_OBJECT, DEFAULT_START, GraspRefineEnv
from grasprefine.learning.crop import grasp_crop, opening_m
from grasprefine.learning.dataset import SPLITS
from grasprefine.learning.model import HEIGHT_UNIT_M, ModelError, default_model_path, load_model, shipped_model_path
from grasprefine.pipeline.config import run_config
from grasprefine.refinement import Action, RefinementSession
from grasprefine.sim import SimConfig

QUICK = CrossDQNTrainConfig(
    episodes=2,
    starts_per_object=2,
    max_steps=3,
    robust=None,
    learner=DQNConfig(learning_rate=1e-3, batch_size=2, learning_starts=2),
)
"""Two 3-step episodes on the bar, judged by the paper's 3 trials, learning from the second transition on."""


def quick_model(seed: int):
    return train_cross_dqn([DEFAULT_OBJECT], default_model_path(), config=QUICK, seed=seed, progress=False)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A cross-object DQN trained for two short episodes on the bar, and its file."""
    model = quick_model(seed=0)
    path = tmp_path_factory.mktemp("cross-dqn") / "model.pt"
    save_q_model(path, model)
    return model, path


def test_the_observation_is_the_encoders_view_of_the_current_grasp(bar_sim):
    net = load_model(default_model_path()).net
    session = RefinementSession(bar_sim, DEFAULT_START)
    env = FeatureObservation(GraspRefineEnv(session=session), net)
    env.reset()
    vector, *_ = env.step(int(Action.X_PLUS))
    rect = env.unwrapped.rect
    assert rect.x == DEFAULT_START.x + 1 and vector.shape == (feature_size(net),) and vector.dtype == np.float32
    crop = grasp_crop(bar_sim.sensed_depth(0), rect, bar_sim.camera, net.crop)
    probability, score = net.predict(crop[None], np.array([opening_m(rect, bar_sim.camera)]))
    features = net.features(torch.from_numpy(crop)[None, None] / HEIGHT_UNIT_M)[0].detach().numpy()
    np.testing.assert_allclose(vector[:-EXTRA_INPUTS], features, rtol=1e-5)
    verdict, relative, angle = vector[-EXTRA_INPUTS:-7], vector[-7:-3], vector[-3:-1]
    assert vector[-1] == pytest.approx(opening_m(rect, bar_sim.camera) / HEIGHT_UNIT_M, rel=1e-6)
    np.testing.assert_allclose(verdict, [probability[0], score[0]], rtol=1e-5)
    np.testing.assert_allclose(relative, [0.1, 0.0, 0.0, 0.0], atol=1e-6)  # one px in x over the scale of 10
    np.testing.assert_allclose(angle, [np.cos(np.deg2rad(rect.theta)), np.sin(np.deg2rad(rect.theta))], rtol=1e-6)


def test_training_is_seeded_learns_only_the_head_and_records_its_episodes(tiny):
    model, _ = tiny
    again, other = quick_model(seed=0), quick_model(seed=1)
    weights = model.q_network.state_dict()
    assert all(torch.equal(v, again.q_network.state_dict()[k]) for k, v in weights.items())
    assert any(not torch.equal(v, other.q_network.state_dict()[k]) for k, v in weights.items())
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        untrained = QNetwork(QUICK.learner.hidden, state_dim=feature_size(model.quality_net)).state_dict()
    assert any(not torch.equal(v, untrained[k]) for k, v in weights.items())  # the head learnt
    shipped_encoder = load_model(default_model_path()).net.state_dict()
    assert all(torch.equal(v, model.quality_net.state_dict()[k]) for k, v in shipped_encoder.items())
    record = model.training
    assert record["episodes"] == 2 and record["objective"] == "paper" and record["objects"] == 1
    assert record["transitions"] == sum(e["steps"] for e in record["history"]) <= 6
    assert all(e["object"] == DEFAULT_OBJECT and 1 <= e["steps"] <= 3 for e in record["history"])


def test_training_continues_a_model_where_it_stopped(tiny):
    model, _ = tiny
    more = train_cross_dqn([DEFAULT_OBJECT], default_model_path(), config=QUICK, seed=2, progress=False, init=model)
    first, later = model.training, more.training
    assert later["episodes"] == 4 and later["history"][:2] == first["history"]
    assert later["transitions"] == first["transitions"] + sum(e["steps"] for e in later["history"][2:])
    assert later["history"][2]["epsilon"] == epsilon_after(QUICK.learner, first["transitions"]) < 1.0
    with pytest.raises(ValueError, match="trained under settings"):
        train_cross_dqn([DEFAULT_OBJECT], default_model_path(), SimConfig(world="realistic"), QUICK, init=model)
    with pytest.raises(ValueError, match="read the encoder"):
        train_cross_dqn([DEFAULT_OBJECT], shipped_model_path("realistic", "robust"), config=QUICK, init=model)


def test_the_model_file_round_trips_and_a_foreign_file_is_refused(tiny, tmp_path):
    model, path = tiny
    loaded = load_q_model(path)
    state = torch.randn(5, feature_size(model.quality_net))
    assert torch.equal(loaded.q_network(state), model.q_network(state))
    assert all(torch.equal(v, loaded.quality_net.state_dict()[k]) for k, v in model.quality_net.state_dict().items())
    assert loaded.settings_digest == SimConfig().digest and loaded.world == "paper"
    assert loaded.training["episodes"] == 2
    with pytest.raises(ModelError, match="is not a grasprefine-crossdqn/1 model"):
        load_q_model(default_model_path())
    with pytest.raises(ModelError, match="no cross-object DQN file"):
        load_q_model(tmp_path / "missing.pt")


def test_the_refiner_keeps_the_budget_and_adapts_a_copy_of_the_network(bar_sim, tiny):
    _, path = tiny
    refiner = make_refiner("cross-dqn", CrossDQNConfig(model_path=str(path)))
    before = {k: v.clone() for k, v in refiner.model_for("paper").q_network.state_dict().items()}
    session = RefinementSession(bar_sim, DEFAULT_START, budget=150)
    result = run_refiner(refiner, session, seed=0)
    again = run_refiner(refiner, RefinementSession(bar_sim, DEFAULT_START, budget=150), seed=0)
    assert result.trials_used <= 150 and result.episode_rewards  # a 40-step episode ended within it
    assert result.history == again.history  # the loaded network is not what the first search trained
    after = refiner.model_for("paper").q_network.state_dict()
    assert all(torch.equal(v, after[k]) for k, v in before.items())


def test_a_world_without_its_own_model_uses_the_realistic_one_and_says_so(bar_sim):
    if shipped_q_model_path("realistic") is None:
        pytest.skip("the realistic world's cross-object DQN is not installed")
    refiner = make_refiner("cross-dqn")
    session = RefinementSession(bar_sim, DEFAULT_START, budget=30)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_refiner(refiner, session, seed=0, verify=False)
    kinds = {type(w.message) for w in caught}
    assert ObjectiveMismatchWarning in kinds and PhysicsMismatchWarning in kinds
    assert any("train_cross_dqn.py" in str(w.message) for w in caught)


def test_the_shipped_model_learned_the_realistic_world_on_training_objects_only():
    path = shipped_q_model_path("realistic")
    assert path is not None, "the realistic world's cross-object DQN must ship with the package"
    model = load_q_model(path)
    assert model.world == "realistic" and model.settings_digest == SimConfig(world="realistic").digest
    first, last = (int(re.fullmatch(r"urdfs:(\d+)", spec).group(1)) for spec in model.training["object_range"])
    assert {first, last} <= set(SPLITS["train"]) and model.training["objective"] == "robust"
    assert all(int(e["object"].split(":")[1]) in SPLITS["train"] for e in model.training["history"])


def test_its_settings_come_from_a_run_configuration():
    config = run_config({"cross-dqn": {"dqn": {"epsilon_start": 0.2, "max_steps": 30}}})
    settings = config.refiner_settings["cross-dqn"]
    assert settings.dqn.epsilon_start == 0.2 and settings.dqn.max_steps == 30 and settings.early_stop
