"""Refiners: the paper's DQN and baselines, one registry, one way to run them.

>>> refiner = make_refiner("dqn")                                   # doctest: +SKIP
>>> result = run_refiner(refiner, RefinementSession(sim, start, budget=9000), seed=0)  # doctest: +SKIP

Adding a refiner: write its module (a frozen config dataclass and a class following :class:`Refiner`) and
add one entry to :data:`REFINERS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from grasprefine.agents.base import EpisodeLog, RefinementResult, Refiner, run_refiner
from grasprefine.agents.baselines import (
    CEMConfig,
    CEMRefiner,
    HillClimbConfig,
    HillClimbRefiner,
    RandomWalkConfig,
    RandomWalkRefiner,
)
from grasprefine.agents.cem_screen import CEMThenScreenConfig, CEMThenScreenRefiner
from grasprefine.agents.cross_dqn import CrossDQNConfig, CrossDQNRefiner
from grasprefine.agents.dqn import DQNConfig, DQNRefiner
from grasprefine.agents.learned import LearnedConfig, LearnedRefiner
from grasprefine.agents.screen import ScreenConfig, ScreenRefiner


@dataclass(frozen=True)
class RefinerEntry:
    """One registered refiner.

    Attributes:
        refiner: the refiner class, built from an instance of ``config`` (or None for the defaults).
        config: its frozen config dataclass; ``config()`` holds the defaults.
        description: one line for help texts.
    """

    refiner: type[Refiner]
    config: type
    description: str


REFINERS: dict[str, RefinerEntry] = {
    "dqn": RefinerEntry(DQNRefiner, DQNConfig, "the paper's per-object DQN (Algorithm 1)"),
    "hill": RefinerEntry(HillClimbRefiner, HillClimbConfig, "greedy hill climbing over the 8 neighbours, restarts"),
    "cem": RefinerEntry(CEMRefiner, CEMConfig, "cross-entropy method over continuous (x, y, θ, w)"),
    "random": RefinerEntry(RandomWalkRefiner, RandomWalkConfig, "random walks of Table I moves from the best so far"),
    "learned": RefinerEntry(
        LearnedRefiner, LearnedConfig, "grasp-quality network trained across objects, proposals verified in simulation"
    ),
    "screen": RefinerEntry(
        ScreenRefiner, ScreenConfig, "a grid over the whole object, one cheap look at each, the best looks evaluated"
    ),
    "cem-screen": RefinerEntry(
        CEMThenScreenRefiner,
        CEMThenScreenConfig,
        "CEM on a share of the budget, then the screen unless CEM met the stop rule",
    ),
    "cross-dqn": RefinerEntry(
        CrossDQNRefiner, CrossDQNConfig, "the paper's DQN trained across objects on the crop, adapting on each object"
    ),
}
"""Registry name → refiner class, config class and description (the name is also the class's ``name``)."""


def make_refiner(name: str, config: Any | None = None) -> Refiner:
    """The refiner registered as ``name``, with ``config`` (an instance of its config class; None: defaults)."""
    if name not in REFINERS:
        raise ValueError(f"unknown refiner {name!r}; choose one of {', '.join(REFINERS)}")
    entry = REFINERS[name]
    if config is not None and not isinstance(config, entry.config):
        raise TypeError(f"refiner {name!r} takes a {entry.config.__name__}, got {type(config).__name__}")
    return entry.refiner(config)


def parse_refiner_budget(text: str, budget_required: bool = False) -> tuple[str, int | None]:
    """``NAME`` or ``NAME:BUDGET`` as a command line writes one refiner at one budget (samples or trials, a
    positive whole number; None where ``text`` gives none).

    Raises:
        ValueError: ``NAME`` is no registered refiner, the budget is not a positive whole number, or it is
            missing where ``budget_required``.
    """
    name, colon, budget = text.partition(":")
    if name not in REFINERS:
        raise ValueError(f"{text!r}: no refiner {name!r}; choose one of {', '.join(REFINERS)}")
    if budget_required and not colon:
        raise ValueError(f"{text!r}: write NAME:BUDGET, e.g. cem:1000")
    if colon and not (budget.isascii() and budget.isdigit() and int(budget) > 0):
        raise ValueError(f"{text!r}: the budget must be a positive whole number")
    return name, int(budget) if colon else None


__all__ = [
    "REFINERS",
    "CEMConfig",
    "CEMRefiner",
    "CEMThenScreenConfig",
    "CEMThenScreenRefiner",
    "CrossDQNConfig",
    "CrossDQNRefiner",
    "DQNConfig",
    "DQNRefiner",
    "EpisodeLog",
    "HillClimbConfig",
    "HillClimbRefiner",
    "LearnedConfig",
    "LearnedRefiner",
    "RandomWalkConfig",
    "RandomWalkRefiner",
    "RefinementResult",
    "Refiner",
    "RefinerEntry",
    "ScreenConfig",
    "ScreenRefiner",
    "make_refiner",
    "parse_refiner_budget",
    "run_refiner",
]
