"""A local search, then a look over the whole object: CEM from ``s_init``, and the screen where CEM fails.

The two refiners fail different objects. CEM searches the neighbourhood of the start grasp; where the robust
grasps lie elsewhere on the object (another closing direction, another part), it spends its budget in vain.
The screen (:class:`~grasprefine.agents.screen.ScreenRefiner`) looks over a grid on the whole object, but its
looks leave few samples to confirm a grasp whose robust success is near the threshold, which CEM climbs to
from the start. This refiner runs CEM until ``cem_share`` of the session's budget is spent
(:meth:`~grasprefine.refinement.RefinementSession.limited`), then the screen on the rest, unless CEM met the
stop rule (with ``early_stop`` off, the screen always runs). The screen's looks take at most its
``look_share`` of the rest. Under ``robust`` the default grid's 648 looks fit from 2,000 samples on, leaving
350 or more for evaluations; at 1,000 samples the screen gets 500–600, looks at 300–390 grasps of its grid and
has ≈ 200 left, two evaluations: this refiner is meant for 2,000 samples or more (docs/benchmarks.md).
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
        cem: the first stage's settings (their ``early_stop`` is set to this refiner's).
        screen: the second stage's settings (their ``early_stop`` is set to this refiner's; ``look_share`` is
            a share of the budget left to the screen).
        cem_share: CEM runs until this share of the session's budget is spent in all (simulated trials; under
            ``robust``, uncertainty samples), the start grasp's evaluation included. A session without a
            budget needs ``cem.iterations``.
        early_stop: stop once a grasp meets the stop rule (then the screen does not run).
    """

    cem: CEMConfig = field(default_factory=CEMConfig)
    screen: ScreenConfig = field(default_factory=ScreenConfig)
    cem_share: float = 0.5
    early_stop: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.cem_share < 1:
            raise ValueError(f"cem_share must be in (0, 1), got {self.cem_share}")
        # The stages stop as the whole does, and the saved settings say so.
        object.__setattr__(self, "cem", replace(self.cem, early_stop=self.early_stop))
        object.__setattr__(self, "screen", replace(self.screen, early_stop=self.early_stop))


class CEMThenScreenRefiner(ConfiguredRefiner[CEMThenScreenConfig]):
    """CEM on a share of the budget, then the screen over the whole object on the rest."""

    name: ClassVar[str] = "cem-screen"
    config_type = CEMThenScreenConfig

    def search(self, session: RefinementSession, rng: np.random.Generator, log: EpisodeLog) -> None:
        """CEM until the stop rule or its share of the budget, then the screen (see the module docstring).

        Raises:
            ValueError: a session without a budget, and CEM without ``iterations`` (it would never hand over).
        """
        config = self.config
        if session.budget is None and config.cem.iterations is None:
            raise ValueError("cem-screen without a budget needs cem.iterations (CEM would never hand over)")
        share = None if session.budget is None else int(config.cem_share * session.budget)
        with session.limited(share):
            CEMRefiner(config.cem).search(session, rng, log)
        if config.early_stop and session.solved:
            return
        screen = config.screen
        if session.budget is not None:  # the screen's look share is of the budget left to it
            screen = replace(screen, look_share=screen.look_share * session.remaining / session.budget)
        ScreenRefiner(screen).search(session, rng, log)
