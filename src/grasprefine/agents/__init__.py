"""Refiners: the paper's DQN and baselines, one registry, one way to run them.

>>> refiner = make_refiner("dqn")                                   # doctest: +SKIP
>>> result = run_refiner(refiner, RefinementSession(sim, start, budget=9000), seed=0)  # doctest: +SKIP
"""

from grasprefine.agents.base import RefinementResult, Refiner, run_refiner
from grasprefine.agents.baselines import (
    CEMConfig,
    CEMRefiner,
    HillClimbConfig,
    HillClimbRefiner,
    RandomWalkConfig,
    RandomWalkRefiner,
)
from grasprefine.agents.dqn import DQNConfig, DQNRefiner

REFINERS = {"dqn": DQNRefiner, "hill": HillClimbRefiner, "cem": CEMRefiner, "random": RandomWalkRefiner}
"""Registry name → refiner class (each takes its own config dataclass)."""
DEFAULT_BUDGET = 9000
"""Simulated trials per refinement: the paper's full DQN budget, 25 episodes × 120 steps × 3 trials."""


def make_refiner(name: str, config: object | None = None) -> Refiner:
    """The refiner registered as ``name``, with ``config`` (None: its defaults)."""
    if name not in REFINERS:
        raise ValueError(f"unknown refiner {name!r}; choose one of {', '.join(REFINERS)}")
    return REFINERS[name](config)


__all__ = [
    "DEFAULT_BUDGET",
    "REFINERS",
    "CEMConfig",
    "CEMRefiner",
    "DQNConfig",
    "DQNRefiner",
    "HillClimbConfig",
    "HillClimbRefiner",
    "RandomWalkConfig",
    "RandomWalkRefiner",
    "RefinementResult",
    "Refiner",
    "make_refiner",
    "run_refiner",
]
