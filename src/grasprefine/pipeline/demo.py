"""``grasprefine demo``: a small run on built-in objects that exercises the refiners within a minute or two."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from grasprefine.objectives import PaperObjective, RobustObjective
from grasprefine.pipeline.config import RefineMode, RunConfig


@dataclass(frozen=True)
class DemoSize:
    """How large the demo is under one objective.

    Attributes:
        objects: urdfs objects.
        budget: simulated trials per refinement (under ``robust``: uncertainty samples).
        refiners: the refiners run on a failed candidate of each object.
        dqn_steps: steps of one DQN episode, so that its budget holds several episodes (a reward curve).
        centre_budget: under ``robust``, samples of the centre phase after a search's success (None: the
            objective's default).
        sample_seed: the seed of the urdfs objects drawn (``RunConfig.sample_seed``).
    """

    objects: int
    budget: int
    refiners: tuple[str, ...]
    dqn_steps: int
    centre_budget: int | None = None
    sample_seed: int = 0


DEMO_SIZES: dict[str, DemoSize] = {
    # 12 objects, the DQN in 30-step episodes (at most 90 trials each): ≈ 1 min on 2 cores.
    PaperObjective.name: DemoSize(12, 300, ("dqn", "cem", "hill", "random"), 30),
    # A robust estimate costs 10–50 uncertainty samples (≈ 0.13 s each on a core), so the realistic world's demo
    # is smaller: 3 objects, 200 samples per refinement, the DQN in 4-step episodes (3–4 episodes), no centre
    # phase (up to 600 samples more per success). Sample seed 27 is the smallest seed whose draw of 3 objects
    # includes urdfs:2, which is ungraspable by geometry in this world, so that the report shows the paper's
    # metric (seed 0 draws none of the ≈ 15 % that are: its rescue column stays empty); urdfs:213 and 697 are
    # graspable, and all 3 are refined. Measured on 2 cores (docs/benchmarks.md): 55 s beside seed 0's 48 s
    # through run_experiment in one session; `grasprefine demo` 53 s.
    RobustObjective.name: DemoSize(3, 200, ("learned", "cem", "dqn", "random"), 4, centre_budget=0, sample_seed=27),
}
"""The demo's size under each objective."""

_DEFAULTS = RunConfig()


def demo_config(
    objective: str = _DEFAULTS.objective, *, objects: int | None = None, budget: int | None = None
) -> RunConfig:
    """The demo's run under ``objective`` (:data:`DEMO_SIZES`; ``objects`` and ``budget`` in place of its size's
    where given): urdfs objects, its refiners on a failed candidate of each, a DQN with short episodes (so its
    reward curve spans several episodes within the budget).

    Raises:
        ValueError: ``objective`` has no demo size.
    """
    if objective not in DEMO_SIZES:
        raise ValueError(f"the demo has no size for the {objective!r} objective; choose one of {', '.join(DEMO_SIZES)}")
    size = DEMO_SIZES[objective]
    dqn = dataclasses.replace(_DEFAULTS.refiner_config("dqn"), max_steps=size.dqn_steps)
    objective_settings = {}
    if size.centre_budget is not None:
        objective_settings[objective] = dataclasses.replace(
            _DEFAULTS.objective_settings[objective], centre_budget=size.centre_budget
        )
    return RunConfig(
        objects=size.objects if objects is None else objects,
        sample_seed=size.sample_seed,
        refiners=size.refiners,
        refine=RefineMode.FAILED.value,
        budget=size.budget if budget is None else budget,
        refiner_settings={"dqn": dqn},
        objective=objective,
        objective_settings=objective_settings,
    )
