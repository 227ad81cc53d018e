"""A local search, then a look over the whole object: CEM from ``s_init``, and the screen where CEM fails.

The two refiners fail different objects. CEM searches the neighbourhood of the start grasp; where the robust
grasps lie elsewhere on the object (another closing direction, another part), it spends its budget in vain.
The screen (:class:`~grasprefine.agents.screen.ScreenRefiner`) looks over a grid on the whole object, but its
looks leave few samples to confirm a grasp whose robust success is near the threshold, which CEM climbs to
from the start. This refiner runs CEM on ``cem_share`` of the session's budget
(:meth:`~grasprefine.refinement.RefinementSession.limited`); the stop rule not met, the screen takes the rest
of the budget, the grasps CEM simulated free from the session's cache.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from grasprefine.agents.base import EpisodeLog
from grasprefine.agents.baselines import CEMConfig, CEMRefiner
from grasprefine.agents.configured import ConfiguredRefiner
from grasprefine.agents.screen import ScreenConfig, ScreenRefiner
from grasprefine.refinement import RefinementSession


@dataclass(frozen=True)
class CEMThenScreenConfig:
    """Settings of :class:`CEMThenScreenRefiner`.

    Attributes:
        cem: the first stage's settings (its ``early_stop`` is this refiner's).
        screen: the second stage's settings (its ``early_stop`` is this refiner's).
        cem_share: share of the session's budget CEM may spend before the screen takes the rest (with no
            budget, CEM runs its own course: until the stop rule, or its ``iterations``).
        early_stop: stop once a grasp meets the stop rule.
    """

    cem: CEMConfig = field(default_factory=CEMConfig)
    screen: ScreenConfig = field(default_factory=ScreenConfig)
    cem_share: float = 0.5
    early_stop: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.cem_share < 1:
            raise ValueError(f"cem-screen cem_share must be in (0, 1), got {self.cem_share}")


class CEMThenScreenRefiner(ConfiguredRefiner[CEMThenScreenConfig]):
    """CEM on a share of the budget, then the screen over the whole object on the rest."""

    name: ClassVar[str] = "cem-screen"
    config_type = CEMThenScreenConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """CEM until the stop rule or its share of the budget, then the screen (see the module docstring)."""
        config = self.config
        cem = CEMRefiner(replace(config.cem, early_stop=config.early_stop))
        screen = ScreenRefiner(replace(config.screen, early_stop=config.early_stop))
        share = None if session.budget is None else int(config.cem_share * session.budget)
        with session.limited(share):
            cem.search(session, rng, log)
        if not (config.early_stop and session.solved):
            screen.search(session, rng, log)
