"""The configuration of an experiment run: one frozen dataclass, loadable from TOML, saved in the run.

A TOML file may set any field; nested settings go in tables named after the fields::

    objects = 300
    refiners = ["dqn", "cem"]
    budget = 9000
    objective = "robust"     # top-level keys before any table

    [sim.gripper]
    grip_force = 30.0

    [dqn]
    early_stop = false

    [robust]
    target_p = 0.9
    centre_budget = 480
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from grasprefine.agents import (
    DEFAULT_BUDGET,
    REFINERS,
    CEMConfig,
    DQNConfig,
    HillClimbConfig,
    LearnedConfig,
    RandomWalkConfig,
)
from grasprefine.labeling import LabelerConfig
from grasprefine.refinement.objective import Objective, parse_objective
from grasprefine.robust import RobustConfig
from grasprefine.sim import SimConfig


class RefineMode(StrEnum):
    """Which objects a run refines (``RunConfig.refine``)."""

    UNGRASPABLE = "ungraspable"
    """The objects ungraspable by geometry (every candidate fails): the paper's experiment."""
    FAILED = "failed"
    """Also the graspable objects with at least one failed candidate (exercises the refiners on easy datasets)."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines the results of a run.

    Attributes:
        dataset: ``urdfs`` (pybullet's random URDFs), a folder of URDF objects (``*/model.urdf`` or ``*.urdf``)
            or a folder of ``.obj``/``.stl``/``.ply`` meshes.
        objects: how many objects to sample from the dataset (None: all).
        sample_seed: seed of the object sample.
        refiners: refiners to run on each object to refine, by registry name.
        refine: a :class:`RefineMode` value: ``ungraspable`` (the paper: objects whose candidates all fail) or
            ``failed`` (also objects with at least one failed candidate; exercises the refiners on easy datasets).
        trials: trials per grasp (N), for candidates, refinement and verification.
        seed: the run's seed: trial perturbations, the choice of the failed candidate, the refiners' randomness.
        budget: simulated trials per refinement (cache hits free).
        stop_score: under ``paper``, a grasp succeeding in all trials with this mean score ends a refinement.
        objective: ``paper`` (N trials, all must succeed) or ``robust`` (robust success over uncertainty
            samples, for candidates, refinement and verification; see :data:`~grasprefine.refinement.OBJECTIVES`).
        robust: the robust estimator, centre phase and verification settings (``robust`` objective).
        sim: simulator settings.
        labeler: labeller settings.
        dqn: the DQN's hyperparameters.
        hill: hill climbing's settings.
        cem: the cross-entropy method's settings.
        random: the random walk's settings.
        learned: the learned refiner's settings (its model file: None, the shipped model).
    """

    dataset: str = "urdfs"
    objects: int | None = 300
    sample_seed: int = 0
    refiners: tuple[str, ...] = ("dqn",)
    refine: str = RefineMode.UNGRASPABLE.value
    trials: int = 3
    seed: int = 0
    budget: int = DEFAULT_BUDGET
    stop_score: float = 0.95
    objective: str = Objective.PAPER.value
    robust: RobustConfig = field(default_factory=RobustConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    labeler: LabelerConfig = field(default_factory=LabelerConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig)
    hill: HillClimbConfig = field(default_factory=HillClimbConfig)
    cem: CEMConfig = field(default_factory=CEMConfig)
    random: RandomWalkConfig = field(default_factory=RandomWalkConfig)
    learned: LearnedConfig = field(default_factory=LearnedConfig)

    def __post_init__(self) -> None:
        unknown = [r for r in self.refiners if r not in REFINERS]
        if unknown:
            raise ValueError(f"unknown refiner(s) {', '.join(unknown)}; choose from {', '.join(REFINERS)}")
        if self.refine not in tuple(RefineMode):
            raise ValueError(f"refine must be one of {', '.join(RefineMode)}, got {self.refine!r}")
        least = self.robust.max_evaluation_samples
        if parse_objective(self.objective) is Objective.ROBUST and self.budget < least:
            raise ValueError(f"the robust objective needs budget ≥ {least} (robust.max_samples, twice with confirm)")
        if self.trials < 1 or self.budget < self.trials:
            raise ValueError(f"need trials ≥ 1 and budget ≥ trials, got trials={self.trials}, budget={self.budget}")

    def refiner_config(self, name: str) -> Any:
        """The settings of refiner ``name``."""
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dictionary (tuples as lists), as saved in the run."""
        return dataclasses.asdict(self)


_SCALARS: dict[type, tuple[tuple[type, ...], str]] = {
    bool: ((bool,), "true or false"),
    int: ((int,), "an integer"),
    float: ((int, float), "a number"),
    str: ((str,), "a string"),
}
"""Per scalar setting type: the value types it accepts (an integer is a float setting's value too) and their
name in an error."""


def build(cls: type, values: dict[str, Any], where: str = "") -> Any:
    """Instantiate dataclass ``cls`` from nested ``values``, or raise one ValueError naming the place.

    An unknown key, a value of the wrong type (:func:`_setting`) and a value the dataclass refuses are
    errors; the message names the key (``robust.target_p``) or the section (``[robust]``).
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown setting(s) {', '.join(where + k for k in unknown)}")
    kwargs = {key: _setting(value, hints[key], where + key) for key, value in values.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:  # a value the dataclass's own checks refuse
        section = f"[{where.removesuffix('.')}] " if where else ""
        raise ValueError(f"{section}{error}") from error


def _setting(value: Any, hint: Any, name: str) -> Any:
    """``value`` as setting ``name`` of type ``hint`` holds it, or a ValueError naming ``name``.

    Tables become dataclasses (:func:`build`), lists tuples; scalars are checked against their type and an
    integer in a float setting becomes a float (so ``30`` and ``30.0`` are the same settings, with the same
    digest). ``X | None`` accepts None; other hints (enums, unions of several types) are left to the dataclass.
    """
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        others = [arg for arg in typing.get_args(hint) if arg is not type(None)]
        if value is None or len(others) != 1:
            return value
        hint = others[0]
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ValueError(f"{name} must be a table of settings, got {value!r}")
        return build(hint, value, f"{name}.")
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple):
            raise ValueError(f"{name} must be a list, got {value!r}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(args) != len(value):
            raise ValueError(f"{name} must be a list of {len(args)} values, got {value!r}")
        return tuple(_setting(item, arg, f"{name}[{i}]") for i, (arg, item) in enumerate(zip(args, value, strict=True)))
    if hint in _SCALARS:
        accepted, description = _SCALARS[hint]
        if not isinstance(value, accepted) or (isinstance(value, bool) and hint is not bool):
            raise ValueError(f"{name} must be {description}, got {value!r}")
        return float(value) if hint is float else value
    return value


def load_config(path: Path | None, **overrides: Any) -> RunConfig:
    """A run configuration from a TOML file (optional) with command-line ``overrides`` on top (None: unset)."""
    values: dict[str, Any] = {}
    if path is not None:
        try:
            values = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as error:
            raise ValueError(f"cannot read config {path}: {error}") from error
    values.update({k: v for k, v in overrides.items() if v is not None})
    return build(RunConfig, values)


def config_from_dict(values: dict[str, Any]) -> RunConfig:
    """The configuration saved in a run (see :meth:`RunConfig.to_dict`)."""
    return build(RunConfig, values)
