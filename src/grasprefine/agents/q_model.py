"""The cross-object DQN's network: the grasp-quality network's crop encoder under the paper's Q-head.

The paper's DQN (§III-D) sees only the grasp relative to ``s_init``, so it learns one object at a time. Here the
Q-network sees what generalises across objects: the observation of a grasp is a vector of

* the crop encoder's features (the convolution blocks of a trained
  :class:`~grasprefine.learning.model.GraspQualityNet`, frozen: they already tell graspable from not),
* that network's own verdict on the grasp (success probability and predicted mean score),
* the grasp relative to ``s_init`` (the paper's 4-D state, lattice units over ``relative_scale``),
* the grasp's image angle as (cos θ, sin θ) (the moves of Table I are in image axes, the crop in grasp axes;
  θ is wrapped to [-90°, 90°), so sin θ jumps from +1 to −1 across ±90°, where the crop turns by a half-turn),
* its opening on the table plane (metres over :data:`~grasprefine.learning.model.HEIGHT_UNIT_M`),

and the Q-head is the paper's MLP (:class:`~grasprefine.agents.q_learning.QNetwork`: 256-128-64, LayerNorm,
ReLU) from that vector to the values of the 9 moves. A saved model (``.pt``, format :data:`Q_MODEL_FORMAT`,
readable with ``torch.load(weights_only=True)``) holds both networks, the simulator settings of its training
and the training record.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from grasprefine.agents.q_learning import QNetwork
from grasprefine.envs.wrappers import CropObservation
from grasprefine.learning.crop import opening_m
from grasprefine.learning.model import (
    HEIGHT_UNIT_M,
    GraspQualityNet,
    ModelError,
    TrainedInWorld,
    loaded_once,
    net_from_record,
    net_record,
    packaged_model,
)

Q_MODEL_FORMAT = "grasprefine-crossdqn/1"
"""Format tag of a saved cross-object DQN."""
EXTRA_INPUTS = 9
"""Inputs beside the crop features: 2 verdicts, 4 relative offsets, cos θ, sin θ, the opening."""
SHIPPED_Q_MODELS: dict[str, str] = {"realistic": "realistic-dqn.pt"}
"""The package's cross-object DQN files (``grasprefine/learning/models/``) by the world they were trained in."""


def feature_size(quality_net: GraspQualityNet) -> int:
    """Length of the observation vector for ``quality_net``'s encoder."""
    side = quality_net.crop.size // 2 ** len(quality_net.config.channels)
    return quality_net.config.channels[-1] * side * side + EXTRA_INPUTS


@torch.no_grad()
def observation_vectors(
    quality_net: GraspQualityNet, crops: np.ndarray, openings_m: np.ndarray, extras: np.ndarray
) -> np.ndarray:
    """The observation vectors (B, :func:`feature_size`) of B grasps from their crops (B, S, S) in metres, their
    openings (B,) in metres and their relative offsets and angle terms (B, 6), as float32."""
    quality_net.eval()
    crops_t = torch.from_numpy(np.asarray(crops, dtype=np.float32))
    opening_t = torch.from_numpy(np.asarray(openings_m, dtype=np.float32))
    features = quality_net.features(crops_t.unsqueeze(1) / HEIGHT_UNIT_M)
    logits, score = quality_net.verdict(features, opening_t)
    verdicts = torch.stack([torch.sigmoid(logits), score], dim=1)
    scaled_opening = (opening_t / HEIGHT_UNIT_M).unsqueeze(1)
    vector = torch.cat([features, verdicts, torch.from_numpy(np.asarray(extras, np.float32)), scaled_opening], 1)
    return vector.numpy()


class FeatureObservation(gym.ObservationWrapper):
    """Observe a :class:`~grasprefine.envs.GraspRefineEnv` as the cross-object DQN does (see the module
    docstring): a float32 vector of :func:`feature_size`.

    Args:
        env: the environment (its own, relative observation: the wrapper adds the crop itself).
        quality_net: the network whose encoder and verdict the vector holds.
    """

    def __init__(self, env: gym.Env, quality_net: GraspQualityNet) -> None:
        super().__init__(CropObservation(env, quality_net.crop))
        self.quality_net = quality_net
        size = feature_size(quality_net)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), dtype=np.float32)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The vector of the current grasp, from the crop observation."""
        grasp_env = self.env.unwrapped
        rect, camera = grasp_env.rect, grasp_env.session.simulator.camera
        angle = np.deg2rad(rect.theta)
        extras = np.concatenate([observation["state"], [np.cos(angle), np.sin(angle)]])[None]
        return observation_vectors(
            self.quality_net, observation["crop"][None], np.array([opening_m(rect, camera)]), extras
        )[0]


@dataclass(frozen=True)
class SavedQModel(TrainedInWorld):
    """A trained cross-object DQN with what it was trained on.

    Attributes:
        quality_net: the frozen crop encoder and verdict (eval mode).
        q_network: the Q-head.
        settings_digest: digest of the simulator settings it was trained under.
        sim_config: those settings, as a dictionary.
        training: the training run's record (objects, episodes, transitions, seed, curves).
    """

    quality_net: GraspQualityNet
    q_network: QNetwork
    settings_digest: str
    sim_config: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)


def save_q_model(path: Path, model: SavedQModel) -> None:
    """Write ``model`` to ``path`` (parents created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    networks = {
        "quality_net": net_record(model.quality_net),
        "hidden": list(model.q_network.hidden),
        "q_state_dict": {k: v.detach().clone() for k, v in model.q_network.state_dict().items()},
    }
    record = {"format": Q_MODEL_FORMAT, **networks, "settings_digest": model.settings_digest}
    torch.save(record | {"sim_config": model.sim_config, "training": model.training}, path)


def load_q_model(path: Path) -> SavedQModel:
    """The cross-object DQN at ``path``.

    Raises:
        ModelError: no such file, or not a model of this format.
    """
    if not Path(path).is_file():
        raise ModelError(f"no cross-object DQN file at {path}")
    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict) or data.get("format") != Q_MODEL_FORMAT:
        raise ModelError(f"{path} is not a {Q_MODEL_FORMAT} model")
    quality_net = net_from_record(data["quality_net"])
    q_network = QNetwork(tuple(data["hidden"]), state_dim=feature_size(quality_net))
    q_network.load_state_dict(data["q_state_dict"])
    return SavedQModel(quality_net, q_network, data["settings_digest"], data["sim_config"], data["training"])


shared_q_model = loaded_once(load_q_model)
""":func:`load_q_model` of a file, read once per process (:func:`~grasprefine.learning.model.loaded_once`)."""


def shipped_q_model_path(world: str, *, present: bool = True) -> Path | None:
    """The package's cross-object DQN for ``world`` (:data:`SHIPPED_Q_MODELS`); None where none is registered or
    (``present``) its file is not in the package."""
    return packaged_model(SHIPPED_Q_MODELS.get(world), present=present)
