"""The grasp-quality network: a small CNN scoring a grasp from its aligned depth crop and opening.

Inputs: the crop of :mod:`grasprefine.learning.crop` (heights above the table, metres) and the opening in
metres; outputs: the logit of the probability that the grasp succeeds in all N trials, and its predicted mean
score (paper eq. 1, in [-1, 1]). A saved model (``.pt``, a plain dictionary readable with
``torch.load(weights_only=True)``) carries its architecture, its crop geometry and the simulator settings it
was trained under, so it can warn when used under other physics.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from grasprefine.learning.config import ModelConfig
from grasprefine.learning.crop import CropConfig
from grasprefine.types import GraspRefineError

MODEL_FORMAT = "grasprefine-gqnet/1"
"""Format tag of a saved model."""
HEIGHT_UNIT_M = 0.05
"""Heights and openings are divided by this (metres) before entering the network."""


class ModelError(GraspRefineError):
    """A model file cannot be read (missing, another format)."""


class GraspQualityNet(nn.Module):
    """Crop + opening → (success logit, predicted mean score)."""

    def __init__(self, config: ModelConfig | None = None, crop: CropConfig | None = None) -> None:
        super().__init__()
        self.config = config or ModelConfig()
        self.crop = crop or CropConfig()
        layers: list[nn.Module] = []
        previous = 1
        for i, channels in enumerate(self.config.channels):
            kernel = 5 if i == 0 else 3
            layers += [nn.Conv2d(previous, channels, kernel, padding=kernel // 2), nn.ReLU(), nn.MaxPool2d(2)]
            previous = channels
        self.features = nn.Sequential(*layers, nn.Flatten())
        side = self.crop.size // 2 ** len(self.config.channels)
        if side < 1:
            raise ValueError(f"a {self.crop.size} px crop is too small for {len(self.config.channels)} pooling blocks")
        self.head = nn.Sequential(
            nn.Linear(previous * side * side + 1, self.config.hidden), nn.ReLU(), nn.Linear(self.config.hidden, 2)
        )

    def forward(self, crops: torch.Tensor, opening: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``crops`` (B, S, S) heights in metres, ``opening`` (B,) metres → (logits (B,), scores (B,))."""
        return self.verdict(self.features(crops.unsqueeze(1) / HEIGHT_UNIT_M), opening)

    def verdict(self, features: torch.Tensor, opening: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The head on encoder ``features`` (B, F) and ``opening`` (B,) metres → (logits (B,), scores (B,))."""
        out = self.head(torch.cat([features, (opening / HEIGHT_UNIT_M).unsqueeze(1)], dim=1))
        return out[:, 0], torch.tanh(out[:, 1])

    @torch.no_grad()
    def predict(self, crops: np.ndarray, opening_m: np.ndarray, batch: int = 512) -> tuple[np.ndarray, np.ndarray]:
        """Success probabilities and predicted mean scores of many grasps (NumPy in, NumPy out)."""
        self.eval()
        probabilities, scores = [], []
        for start in range(0, len(crops), batch):
            logits, score = self(
                torch.from_numpy(np.asarray(crops[start : start + batch], dtype=np.float32)),
                torch.from_numpy(np.asarray(opening_m[start : start + batch], dtype=np.float32)),
            )
            probabilities.append(torch.sigmoid(logits).numpy())
            scores.append(score.numpy())
        if not probabilities:
            return np.zeros(0, np.float32), np.zeros(0, np.float32)
        return np.concatenate(probabilities), np.concatenate(scores)


class TrainedInWorld:
    """The world and objective of a saved model's training, read from its ``sim_config`` and ``training`` record
    (a base of the saved models)."""

    sim_config: dict[str, Any]
    training: dict[str, Any]

    @property
    def world(self) -> str:
        """The world its training data were simulated in (``paper`` for models older than worlds)."""
        return str(self.sim_config.get("world", "paper"))

    @property
    def objective(self) -> str:
        """The objective it learned (``paper``: success in all N trials; ``robust``: the robust success rate)."""
        return str(self.training.get("objective", "paper"))


@dataclass(frozen=True)
class SavedModel(TrainedInWorld):
    """A trained network with what it was trained on.

    Attributes:
        net: the network (in eval mode).
        settings_digest: digest of the simulator settings of its training data.
        sim_config: those settings, as a dictionary.
        training: the training run's record (seed, dataset, epochs, validation metrics).
    """

    net: GraspQualityNet
    settings_digest: str
    sim_config: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)


def net_record(net: GraspQualityNet) -> dict[str, Any]:
    """The network as plain data: its architecture, crop geometry and weights (:func:`net_from_record`)."""
    return {
        "model_config": dataclasses.asdict(net.config),
        "crop_config": dataclasses.asdict(net.crop),
        "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
    }


def net_from_record(record: dict[str, Any]) -> GraspQualityNet:
    """The network of a :func:`net_record`, in eval mode."""
    config = ModelConfig(**{**record["model_config"], "channels": tuple(record["model_config"]["channels"])})
    net = GraspQualityNet(config, CropConfig(**record["crop_config"]))
    net.load_state_dict(record["state_dict"])
    net.eval()
    return net


def save_model(path: Path, model: SavedModel) -> None:
    """Write ``model`` to ``path`` (parents created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"format": MODEL_FORMAT, **net_record(model.net), "settings_digest": model.settings_digest}
    torch.save(record | {"sim_config": model.sim_config, "training": model.training}, path)


SHIPPED_MODELS: dict[tuple[str, str], str] = {
    ("paper", "paper"): "default.pt",
    ("realistic", "robust"): "realistic-robust.pt",
}
"""The files of the pretrained models in the package (``grasprefine/learning/models/``), by the world and the
objective they are trained for; a file that is not there has not been trained yet (``benchmarks/train_default.py
--install`` puts it there)."""


def shipped_model_path(world: str, objective: str, *, present: bool = True) -> Path | None:
    """The package's model file for ``world`` and ``objective`` (:data:`SHIPPED_MODELS`); None where none is
    registered or (``present``) its file is not in the package."""
    return packaged_model(SHIPPED_MODELS.get((world, objective)), present=present)


def packaged_model(name: str | None, *, present: bool = True) -> Path | None:
    """The path of the package's model file ``name`` (``grasprefine/learning/models/``); None for no name or
    (``present``) a file that is not in the package."""
    if name is None:
        return None
    path = Path(str(importlib.resources.files("grasprefine.learning") / "models" / name))
    return None if present and not path.is_file() else path


def load_model(path: Path | None = None) -> SavedModel:
    """The model at ``path`` (None: the pretrained model shipped with the package for the paper world).

    Raises:
        ModelError: no such file, or not a model of this format.
    """
    if path is None:
        path = default_model_path()
    if not Path(path).is_file():
        raise ModelError(f"no model file at {path}")
    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
        raise ModelError(f"{path} is not a {MODEL_FORMAT} model")
    return SavedModel(net_from_record(data), data["settings_digest"], data["sim_config"], data["training"])


M = TypeVar("M")


def loaded_once(load: Callable[[Path], M]) -> Callable[[Path], M]:
    """``load`` with its models kept for the process, by file: each file is read once however many refiners and
    objects use it, and again when it changes (its size or modification time, nanoseconds; every version read
    stays kept). ``load`` gets the path as given, so its errors name it so. Callers must not change what they get
    (adapt a copy)."""
    kept: dict[tuple[Path, int, int], M] = {}

    def cached(path: Path) -> M:
        try:
            stat = Path(path).stat()
        except OSError:
            return load(path)  # the loader names the missing file
        version = (Path(path).resolve(), stat.st_size, stat.st_mtime_ns)
        if version not in kept:
            kept[version] = load(path)
        return kept[version]

    return cached


shared_model = loaded_once(load_model)
""":func:`load_model` of a file, read once per process (:func:`loaded_once`)."""


def default_model_path() -> Path:
    """The pretrained model shipped inside the package for the paper world and objective
    (``grasprefine/learning/models/default.pt``)."""
    return packaged_model(SHIPPED_MODELS[("paper", "paper")], present=False)
