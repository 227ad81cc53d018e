"""The paper's future work: one DQN trained across objects, which starts each new object knowing how to move.

The paper's DQN (:mod:`grasprefine.agents.dqn`) learns from nothing on every object, because it sees only
the grasp's offsets from ``s_init``. This refiner runs the same Algorithm 1 (:func:`~grasprefine.agents.q_learning
.train`: Table I moves, the mean score as reward, the session's stop rule, a replay buffer and a target
network), but on the ``state+crop`` observation as the grasp-quality network's encoder reads it
(:mod:`grasprefine.agents.q_model`), and from a Q-network trained beforehand on the episodes of many training
objects (:mod:`grasprefine.agents.cross_dqn_training`). Exploration therefore starts low (ε 0.1, not 1.0): the
network is meant to point at better grasps (docs/benchmarks.md measures how far it does), and it keeps learning
on the object from what the simulator answers.

The model is the configured file, else the one shipped for the session's world
(:data:`~grasprefine.agents.q_model.SHIPPED_Q_MODELS`), else the realistic world's, with an
:class:`~grasprefine.agents.learned.ObjectiveMismatchWarning` naming the command that trains one for the
session's world. A model trained under other simulator settings warns
(:class:`~grasprefine.agents.learned.PhysicsMismatchWarning`), as the learned refiner's does.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from grasprefine.agents.base import EpisodeLog
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.agents.dqn import DQNConfig
from grasprefine.agents.learned import ObjectiveMismatchWarning, check_objective, check_physics
from grasprefine.agents.threads import torch_threads
from grasprefine.envs import GraspRefineEnv
from grasprefine.refinement import RefinementSession

if TYPE_CHECKING:
    from grasprefine.agents.q_model import SavedQModel

TRAIN_COMMAND = "python benchmarks/train_cross_dqn.py --world WORLD --quality MODEL --out FOLDER"
"""How a cross-object DQN is trained for a world (the warning of a world without one; the file it writes is
then given as ``[cross-dqn] model_path``)."""
FALLBACK_WORLD = "realistic"
"""The world whose shipped model serves a world without its own."""


def adaptation_settings() -> DQNConfig:
    """Algorithm 1's settings while a pretrained network refines one object: ε 0.1 (not 1.0), decaying by 0.999
    per step (≈ 0.096 after 40 steps, the 0.05 floor after ≈ 690), a learning rate of 1e-3 (a fifth of the
    paper's: a pretrained network is adjusted, not learnt afresh; not tuned), 40 steps per episode; the paper's
    25 episodes, γ, buffer, batch and target sync."""
    return DQNConfig(epsilon_start=0.1, epsilon_min=0.05, learning_rate=1e-3, max_steps=40)


@dataclass(frozen=True)
class CrossDQNConfig:
    """Settings of :class:`CrossDQNRefiner`.

    Attributes:
        model_path: the model file (None: the one shipped for the session's world).
        dqn: Algorithm 1's settings on the object (:func:`adaptation_settings`); ``dqn.hidden`` is ignored (the
            model's own widths apply).
    """

    model_path: str | None = None
    dqn: DQNConfig = field(default_factory=adaptation_settings)

    @property
    def early_stop(self) -> bool:
        """Whether the refinement ends at the first grasp meeting the stop rule (``dqn.early_stop``)."""
        return self.dqn.early_stop


class CrossDQNRefiner(ConfiguredRefiner[CrossDQNConfig]):
    """Algorithm 1 from a Q-network trained across objects, on the encoder's observation (module docstring)."""

    name: ClassVar[str] = "cross-dqn"
    config_type = CrossDQNConfig

    def model_for(self, world: str) -> SavedQModel:
        """The configured model, else the one shipped for ``world``, else :data:`FALLBACK_WORLD`'s with an
        :class:`ObjectiveMismatchWarning` (each file read once per process).

        Raises:
            ModelError: the file cannot be read, or no model ships at all.
        """
        from grasprefine.agents.q_model import shared_q_model, shipped_q_model_path
        from grasprefine.learning.model import ModelError

        path = Path(self.config.model_path) if self.config.model_path else shipped_q_model_path(world)
        if path is None:
            warnings.warn(
                f"no cross-object DQN ships for the {world} world: using the {FALLBACK_WORLD} world's; train one "
                f"with `{TRAIN_COMMAND}` and give it as model_path (docs/learned.md)",
                ObjectiveMismatchWarning,
                stacklevel=3,
            )
            path = shipped_q_model_path(FALLBACK_WORLD)
        if path is None:
            raise ModelError(f"no cross-object DQN file in the package; train one with `{TRAIN_COMMAND}`")
        return shared_q_model(path)

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """Algorithm 1 on ``session``'s object from the pretrained Q-network (see :class:`Refiner`)."""
        from grasprefine.agents.q_learning import DQNLearner, train
        from grasprefine.agents.q_model import FeatureObservation

        sim = session.simulator
        model = self.model_for(sim.config.world)
        check_objective(model.objective, session.objective.name)
        check_physics(model.settings_digest, sim.config.digest)
        with torch_threads(self.config.dqn.torch_threads):
            learner = DQNLearner(self.config.dqn, copy.deepcopy(model.q_network))  # the shipped one stays as trained
            train(FeatureObservation(GraspRefineEnv(session=session), model.quality_net), learner, rng, log)
