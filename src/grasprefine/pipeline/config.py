"""The configuration of an experiment run: one frozen dataclass, loadable from TOML, saved in the run.

A TOML file may set any field; nested settings go in tables named after the fields, a refiner's or an objective's
settings in the table of its registry name::

    objects = 300
    refiners = ["learned", "cem"]
    budget = 1000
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
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from grasprefine.agents import REFINERS
from grasprefine.evaluation import Judging
from grasprefine.grippers import GRIPPERS, GripperConfig, get_gripper
from grasprefine.labeling import LabelerConfig
from grasprefine.objectives import (
    OBJECTIVES,
    STOP_SCORE,
    TRIALS,
    Objective,
    PaperObjective,
    RobustConfig,
    RobustObjective,
    budget_or_default,
    budget_refusal,
    make_objective,
)
from grasprefine.robots import get_robot
from grasprefine.sim import SimConfig
from grasprefine.sim.engines import engine_entry
from grasprefine.sim.worlds import COMMAND_WORLD, WORLDS


class RefineMode(StrEnum):
    """Which objects a run refines (``RunConfig.refine``)."""

    UNGRASPABLE = "ungraspable"
    """The objects ungraspable by geometry (every candidate fails): the paper's experiment."""
    FAILED = "failed"
    """Also the graspable objects with at least one failed candidate (exercises the refiners on easy datasets)."""


def _refiner_defaults() -> dict[str, Any]:
    return {name: entry.config() for name, entry in REFINERS.items()}


def _objective_defaults() -> dict[str, Any]:
    return {name: entry.config() for name, entry in OBJECTIVES.items() if entry.config is not None}


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines the results of a run.

    Attributes:
        dataset: ``urdfs`` (pybullet's random URDFs), a folder of URDF objects (``*/model.urdf`` or ``*.urdf``)
            or a folder of ``.obj``/``.stl``/``.ply`` meshes.
        objects: how many objects to sample from the dataset (None: all).
        sample_seed: seed of the object sample.
        refiners: refiners to run on each object to refine, by registry name; None: the objective's
            :attr:`~grasprefine.objectives.Objective.default_refiners` (``paper``: ``dqn``, ``robust``:
            ``learned``).
        refine: a :class:`RefineMode` value: ``ungraspable`` (the paper: objects whose candidates all fail) or
            ``failed`` (also objects with at least one failed candidate; exercises the refiners on easy datasets).
        judge_every_candidate: under an objective that judges by more than the N trials (``robust``), judge
            every candidate of every object. Otherwise a run judges only the candidates it needs
            (:attr:`judging`): refining the ``ungraspable`` objects, an object's candidates until one
            succeeds (:func:`~grasprefine.evaluation.judging_order`), the same classes and refinements for about
            a third of the judging on the 300-object run; refining the ``failed`` ones, in a seeded random order
            until one has succeeded and one failed, the first failure the start (a uniform draw among the failed
            candidates, :func:`~grasprefine.evaluation.drawn_order`). The candidates not needed keep their N
            trials but no estimate.
        trials: trials per grasp (N), for candidates, refinement and verification.
        seed: the run's seed: trial perturbations, the choice of the failed candidate (and the order candidates
            are judged in with ``refine = "failed"``), the refiners' randomness.
        budget: simulated trials per refinement (cache hits free); None: the objective's
            :attr:`~grasprefine.objectives.Objective.default_budget` (``paper``: 9,000 trials, ``robust``: 1,000
            uncertainty samples).
        stop_score: under ``paper``, a grasp succeeding in all trials with this mean score ends a refinement.
        objective: a name of :data:`~grasprefine.objectives.OBJECTIVES`: ``paper`` (N trials, all must succeed)
            or ``robust`` (robust success over uncertainty samples), for candidates, refinement and verification.
        sim: simulator settings (``sim.engine``: the physics engine).
        labeler: labeller settings.
        refiner_settings: every registered refiner's settings, by registry name (in a TOML file and in the saved
            configuration, the table of that name: ``[dqn]``, ``[cem]`` …); a refiner left out has its defaults.
        objective_settings: the settings of every registered objective that has any, by name (``[robust]``: the
            robust estimator, centre phase and verification).
    """

    dataset: str = "urdfs"
    objects: int | None = 300
    sample_seed: int = 0
    refiners: tuple[str, ...] | None = None
    refine: str = RefineMode.UNGRASPABLE.value
    judge_every_candidate: bool = False
    trials: int = TRIALS
    seed: int = 0
    budget: int | None = None
    stop_score: float = STOP_SCORE
    objective: str = PaperObjective.name
    sim: SimConfig = field(default_factory=SimConfig)
    labeler: LabelerConfig = field(default_factory=LabelerConfig)
    refiner_settings: dict[str, Any] = field(default_factory=_refiner_defaults)
    objective_settings: dict[str, Any] = field(default_factory=_objective_defaults)

    def __post_init__(self) -> None:
        if self.refiners is None:  # an unknown objective is a ValueError naming the choices
            object.__setattr__(self, "refiners", make_objective(self.objective).default_refiners)
        unknown = [r for r in self.refiners if r not in REFINERS]
        if unknown:
            raise ValueError(f"refiners {','.join(unknown)}: unknown refiner(s); choose from {', '.join(REFINERS)}")
        if self.refine not in tuple(RefineMode):
            raise ValueError(f"refine must be one of {', '.join(RefineMode)}, got {self.refine!r}")
        try:
            get_robot(self.sim.robot)
        except ValueError as error:  # an unknown robot, named where it is set
            raise ValueError(f"sim.{error}") from error
        try:
            get_gripper(self.sim.gripper)
        except ValueError as error:  # an unknown gripper, or a grip force outside its datasheet range
            raise ValueError(f"sim.gripper.{error}") from error
        engine_entry(self.sim)  # so is an unknown engine, or one that does not model the robot
        settings = {**_refiner_defaults(), **self.refiner_settings}
        for name, value in settings.items():
            expected = REFINERS[name].config if name in REFINERS else None
            if expected is None or not isinstance(value, expected):
                raise ValueError(f"refiner_settings[{name!r}] must be a {getattr(expected, '__name__', 'refiner')}")
        objectives = {**_objective_defaults(), **self.objective_settings}
        for name, value in objectives.items():
            expected = OBJECTIVES[name].config if name in OBJECTIVES else None
            if expected is None or not isinstance(value, expected):
                kind = getattr(expected, "__name__", "registered objective's settings")
                raise ValueError(f"objective_settings[{name!r}] must be a {kind}")
        object.__setattr__(self, "refiner_settings", settings)
        object.__setattr__(self, "objective_settings", objectives)
        if self.trials < 1:
            raise ValueError(f"trials must be at least 1, got {self.trials}")
        objective = self.make_objective()  # an unknown objective is a ValueError naming the choices
        object.__setattr__(self, "budget", budget_or_default(objective, self.budget))
        refusal = budget_refusal(objective, self.budget)
        if refusal is not None:
            raise ValueError(refusal)

    def make_objective(self) -> Objective:
        """The run's objective, built from its settings (N, the stop score and its own table)."""
        return make_objective(self.objective, self.objective_settings.get(self.objective), self.trials, self.stop_score)

    @property
    def judging(self) -> Judging:
        """Which candidates the objective judges: every one (:attr:`judge_every_candidate`); in a run that
        refines a failed candidate of every object (``refine = "failed"``), a random order until one has
        succeeded and one failed; otherwise until the first success."""
        if self.judge_every_candidate:
            return Judging.EVERY
        return Judging.UNTIL_SUCCESS_AND_FAILURE if self.refine == RefineMode.FAILED else Judging.UNTIL_SUCCESS

    @property
    def robust(self) -> RobustConfig:
        """The robust objective's settings (``[robust]``): also what ``grasp --robust`` and the robustness check
        estimate with."""
        return self.objective_settings[RobustObjective.name]

    def refiner_config(self, name: str) -> Any:
        """The settings of refiner ``name``."""
        return self.refiner_settings[name]

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dictionary (tuples as lists), as saved in the run: each refiner's and objective's
        settings under its registry name, beside the run's own fields."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in _KEYED}
        values |= self.refiner_settings | self.objective_settings
        return {key: _plain(v) for key, v in values.items()}


def _plain(value: Any) -> Any:
    """A setting as saved: a config's own ``to_dict`` where it has one (``SimConfig`` resolves what its world
    decides), a dataclass's fields, else the value itself."""
    if isinstance(value, SimConfig):
        return value.to_dict()
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value


_KEYED = ("refiner_settings", "objective_settings")
"""The fields of :class:`RunConfig` keyed by a registry: written, and read back, as one table per name."""
_RENAMED = {("sim", "ur5"): "mount", ("sim", "profile"): "world"}
"""Settings saved under an older name (section, old key) → the current key: runs made then still load."""
_RENAMED_VALUES = {("sim", "world"): {"ideal": "paper"}}
"""Values saved under an older name (section, key: old value → current value)."""
_SAVED_BEFORE: dict[str, Any] = {"judge_every_candidate": True}
"""Run settings added since runs were first saved, with the value that does what a run saved without them did
(before ``judge_every_candidate``, a run estimated every candidate): an old run resumes as it began."""
_SAVED_BEFORE_IN: dict[tuple[str, str], Any] = {("learned", "confirm"): True, ("learned", "centre"): True}
"""The same for settings added to a table a run saves (section, key): before ``learned.confirm`` and
``learned.centre``, the learned refiner's search confirmed its robust successes and was centred like every
search."""


_SCALARS: dict[type, tuple[tuple[type, ...], str]] = {
    bool: ((bool,), "true or false"),
    int: ((int,), "an integer"),
    float: ((int, float), "a number"),
    str: ((str,), "a string"),
}
"""Per scalar setting type: the value types it accepts (an integer is a float setting's value too) and their
name in an error."""


def run_config(values: dict[str, Any]) -> RunConfig:
    """A :class:`RunConfig` from nested ``values`` (a TOML file's, or a saved configuration), or one ValueError
    naming the place: a table named after a refiner or an objective holds its settings (:func:`build`)."""
    values = _with_datasheet_gripper(_renamed(values))
    keyed: dict[str, dict[str, Any]] = {"refiner_settings": {}, "objective_settings": {}}
    for name, entry in REFINERS.items():
        if name in values:
            keyed["refiner_settings"][name] = _setting(values.pop(name), entry.config, name)
    for name, entry in OBJECTIVES.items():
        if entry.config is not None and name in values:
            keyed["objective_settings"][name] = _setting(values.pop(name), entry.config, name)
    hidden = sorted(set(values) & set(_KEYED))
    if hidden:
        raise ValueError(f"unknown setting(s) {', '.join(hidden)}")
    return build(RunConfig, values | keyed)


def _with_datasheet_gripper(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with a ``[sim.gripper]`` table that names a ``model`` completed by that gripper's datasheet
    settings (the table's own keys on top), and the arm's ``[sim.mount] tcp_offset`` its hand's length unless the
    table of the mount says otherwise; an unknown model is left to the checks of :class:`RunConfig`."""
    sim = values.get("sim")
    table = sim.get("gripper") if isinstance(sim, dict) else None
    if not isinstance(table, dict) or table.get("model") not in GRIPPERS:
        return values
    datasheet = dataclasses.asdict(GRIPPERS[table["model"]].config)
    gripper = {**datasheet, **table}
    hand_length = build(GripperConfig, gripper, "sim.gripper.").hand_length
    mount = sim.get("mount", {})
    if isinstance(mount, dict) and "tcp_offset" not in mount:
        mount = {**mount, "tcp_offset": hand_length}
    return values | {"sim": sim | {"gripper": gripper, "mount": mount}}


def _renamed(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with the settings of :data:`_RENAMED` under their current names and the values of
    :data:`_RENAMED_VALUES` under theirs."""
    values = dict(values)
    for (section, old), new in _RENAMED.items():
        table = values.get(section)
        if isinstance(table, dict) and old in table:
            if new in table:
                raise ValueError(f"{section}.{old} is the old name of {section}.{new}: give one of them")
            values[section] = {(new if k == old else k): v for k, v in table.items()}
    for (section, key), names in _RENAMED_VALUES.items():
        table = values.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), str) and table[key] in names:
            values[section] = table | {key: names[table[key]]}
    return values


def build(cls: type, values: dict[str, Any], where: str = "") -> Any:
    """Instantiate dataclass ``cls`` from nested ``values``, or raise one ValueError naming the place.

    An unknown key, a value of the wrong type (:func:`_setting`) and a value the dataclass refuses are
    errors; the message names the key (``robust.target_p must …``), or the section where the dataclass's own
    message names no one key first (``[robust] need 1 <= min_samples <= max_samples …``).
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        known = f" ([{where.removesuffix('.')}] takes {', '.join(sorted(names))})" if where else ""
        raise ValueError(f"unknown setting(s) {', '.join(where + k for k in unknown)}{known}")
    kwargs = {key: _setting(value, hints[key], where + key) for key, value in values.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:  # a value the dataclass's own checks refuse
        message = str(error)
        first, _, rest = message.partition(" ")
        if first in names and rest.startswith("must"):  # "KEY must …": named in full, as the type checks do
            raise ValueError(f"{where}{message}") from error
        section = f"[{where.removesuffix('.')}] " if where else ""
        raise ValueError(f"{section}{message}") from error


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
            quoted = " (a string: write it without the quotes)" if _reads_as(value, hint) else ""
            raise ValueError(f"{name} must be {description}, got {value!r}{quoted}")
        return float(value) if hint is float else value
    return value


def _reads_as(value: Any, hint: type) -> bool:
    """Whether ``value`` is a string whose text, unquoted in TOML, would be a value of scalar type ``hint``."""
    if not isinstance(value, str) or hint is str:
        return False
    try:
        read = tomllib.loads(f"value = {value}")["value"]
    except tomllib.TOMLDecodeError:
        return False
    accepted, _ = _SCALARS[hint]
    return isinstance(read, accepted) and (hint is bool or not isinstance(read, bool))


def load_config(path: Path | None, **overrides: Any) -> RunConfig:
    """A run configuration from a TOML file (optional) with command-line ``overrides`` on top (None: unset);
    what neither sets is :class:`RunConfig`'s default. An error the file's own settings cause names the file."""
    return _named_by_file(path, overrides, _as_given)


def command_config(path: Path | None, world: str | None = None, **overrides: Any) -> RunConfig:
    """What ``grasprefine run`` runs: :func:`load_config`'s settings, in ``world`` when given, else in the file's
    ``[sim] world``, else in :data:`~grasprefine.sim.worlds.COMMAND_WORLD`; judged by the objective that the
    ``overrides`` or the file name, else by the world's own (:attr:`~grasprefine.sim.worlds.World.objective`)."""
    return _named_by_file(path, overrides, lambda values: _in_world(values, world))


def _as_given(values: dict[str, Any]) -> dict[str, Any]:
    return values


def _in_world(values: dict[str, Any], world: str | None) -> dict[str, Any]:
    """``values`` in ``world``, the file's or the command's default one, judged by its objective unless they
    name one (:func:`command_config`)."""
    values = _renamed(values)
    sim = values.get("sim", {})
    if not isinstance(sim, dict):
        return values  # RunConfig's error names the setting
    chosen = world or sim.get("world", COMMAND_WORLD)
    values["sim"] = sim | {"world": chosen}
    if "objective" not in values and isinstance(chosen, str) and chosen in WORLDS:  # else RunConfig names it
        values["objective"] = WORLDS[chosen].objective
    return values


def _named_by_file(
    path: Path | None, overrides: dict[str, Any], complete: Callable[[dict[str, Any]], dict[str, Any]]
) -> RunConfig:
    """:func:`run_config` of the file's settings with ``overrides`` on top, both ``complete``-d; an error
    prefixed with ``path`` where the file's settings alone (completed the same way) are refused with the same
    message: an error of the command line's options is not the file's, nor one they would have hidden."""
    values = _file_and_overrides(path, overrides)  # a file it cannot read: that error names the file
    try:
        return run_config(complete(values))
    except ValueError as error:
        if path is not None and _refusal(lambda: run_config(complete(_file_and_overrides(path, {})))) == str(error):
            raise ValueError(f"{path}: {error}") from error
        raise


def _refusal(build_it: Callable[[], Any]) -> str | None:
    """The message of the ValueError ``build_it`` raises, None where it raises none."""
    try:
        build_it()
    except ValueError as error:
        return str(error)
    return None


def _file_and_overrides(path: Path | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """The settings of the TOML file at ``path`` (none without one) with the ``overrides`` that are set on top."""
    values: dict[str, Any] = {}
    if path is not None:
        try:
            values = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as error:
            raise ValueError(f"cannot read config {path}: {error}") from error
    values.update({k: v for k, v in overrides.items() if v is not None})
    return values


def config_from_dict(values: dict[str, Any]) -> RunConfig:
    """The configuration saved in a run (see :meth:`RunConfig.to_dict`); a setting added since it was saved
    takes the value that does what the run did then (:data:`_SAVED_BEFORE`, :data:`_SAVED_BEFORE_IN`), not
    today's default."""
    values = _SAVED_BEFORE | values
    for (section, key), value in _SAVED_BEFORE_IN.items():
        table = values.get(section)
        if isinstance(table, dict) and key not in table:
            values[section] = table | {key: value}
    return run_config(values)
