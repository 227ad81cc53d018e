"""What the command modules share: the option and argument types whose meaning is the same in every command,
the error wrapper of a command, printing a result as JSON or text, and the settings built from options.

Importing it loads the registries the help texts quote (worlds, robots, objectives and the run's defaults).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
import json
import select
import sys
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer

from grasprefine.grippers import GRIPPERS, GripperConfig, check_grip_force
from grasprefine.labeling import LabelerConfig
from grasprefine.objectives import OBJECTIVES, Objective, make_objective
from grasprefine.pipeline import RunConfig
from grasprefine.robots import ROBOTS
from grasprefine.sim.engines import ENGINES
from grasprefine.sim.worlds import COMMAND_WORLD, WORLDS
from grasprefine.types import GraspRect, GraspRefineError

if TYPE_CHECKING:
    from grasprefine.sim import SimConfig

DEFAULTS = RunConfig()
"""The run configuration's defaults, quoted in the help texts."""
BUDGET_DEFAULTS = ", ".join(f"{make_objective(name).default_budget} under {name}" for name in OBJECTIVES)
"""Each objective's default refinement budget, for help texts."""
REFINER_DEFAULTS = ", ".join(f"{','.join(make_objective(name).default_refiners)} under {name}" for name in OBJECTIVES)
"""Each objective's default refiners, for help texts."""


def names_of(registry: dict[str, Any]) -> str:
    """A registry's names, comma-separated."""
    return ", ".join(registry)


def choices(registry: dict[str, str]) -> str:
    """Help text listing a registry's names with what each means."""
    return "; ".join(f"{name}: {meaning}" for name, meaning in registry.items()) + "."


OBJECTIVE_CHOICES = choices({name: entry.description for name, entry in OBJECTIVES.items()})
"""The objectives with what each means, for help texts."""


def rect_option(help_text: str) -> Any:
    """The type of a required ``--rect X Y THETA W`` option (pixels, degrees) with its help text."""
    return Annotated[tuple[float, float, float, float], typer.Option("--rect", help=help_text)]


def rectangle(rect: tuple[float, float, float, float]) -> GraspRect:
    """The grasp rectangle ``--rect X Y THETA W`` gives, or one error line naming it (a width of 0 or less)."""
    try:
        return GraspRect(*rect)
    except ValueError as error:
        fail(f"--rect {' '.join(f'{value:g}' for value in rect)}: {error}")


ObjectArg = Annotated[
    str,
    typer.Argument(
        metavar="OBJECT",
        help="Object: urdfs:N, box:LxWxH, cylinder:RxH (metres) or a path to an .obj/.stl/.ply mesh in metres.",
    ),
]
RunDirArg = Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Folder of a run (holds results.sqlite).")]
BackendOpt = Annotated[
    str, typer.Option("--camera-backend", help="Overhead rendering: auto, gl (MUJOCO_GL) or raycast (GL-free).")
]
WorldOpt = Annotated[
    str,
    typer.Option(
        "--world",
        help="Physics and sensing: "
        + "; ".join(f"{name}: {world.summary}" for name, world in WORLDS.items())
        + f" (default {COMMAND_WORLD}).",
    ),
]
RobotOpt = Annotated[str, typer.Option("--robot", help=f"Gripper mounting: {', '.join(ROBOTS)}.")]
ENGINE_CHOICES = choices({name: entry.description for name, entry in ENGINES.items()})
"""The physics engines with what each is, for help texts."""
EngineOpt = Annotated[str, typer.Option("--engine", help=f"Physics engine of the trials: {ENGINE_CHOICES}")]
GRIPPER_CHOICES = choices({name: gripper.description for name, gripper in GRIPPERS.items()})
"""The grippers with what each is, for help texts."""
GripperOpt = Annotated[str, typer.Option("--gripper", help=f"Gripper, with its datasheet settings: {GRIPPER_CHOICES}")]
GripForceOpt = Annotated[
    float | None,
    typer.Option(
        "--grip-force",
        metavar="N",
        help="Squeeze of each finger, newtons, within the gripper's datasheet range (default: the gripper's, 20 N).",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of text.")]
TrialSeedOpt = Annotated[int, typer.Option("--seed", min=0, help="Seed of the trial perturbations.")]
TrialsOpt = Annotated[int, typer.Option(min=1, help="Trials per grasp (N).")]
WORLD_OBJECTIVES = ", ".join(f"{world.objective} in {name}" for name, world in WORLDS.items())
"""Each world's objective, for help texts."""
ObjectiveOpt = Annotated[
    str | None,
    typer.Option(
        "--objective",
        help=f"What makes a grasp successful: {OBJECTIVE_CHOICES[:-1]} (default: the world's: {WORLD_OBJECTIVES}).",
    ),
]
RefinerSettingOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--refiner-setting",
        metavar="KEY=VALUE",
        help="One setting of the refiner, as its table in a run's TOML file writes it (e.g. centre=true for the "
        "learned refiner, early_stop=false, 'offset=[10, 10, 30, 10]' quoted for the shell); repeat for more.",
    ),
]


def refiner_config(name: str, pairs: Sequence[str] | None) -> Any:
    """The settings of refiner ``name``: its defaults with ``--refiner-setting`` ``KEY=VALUE`` pairs on top, each
    read as the TOML line ``KEY = VALUE`` (a dotted KEY reaches into a nested table; a VALUE that is no TOML value
    and starts with no quote or bracket, such as a path, is text). One line and exit status 2 for a pair that is
    not one ``KEY=VALUE`` line, a key given twice, an unknown refiner or key, a value the refiner refuses, or a
    ``model_path`` that is no file: all before anything is loaded."""
    from grasprefine.agents import REFINERS
    from grasprefine.pipeline.config import build

    if name not in REFINERS:
        fail(f"--refiner {name!r}: choose one of {names_of(REFINERS)}")
    values: dict[str, Any] = {}
    for pair in pairs or ():
        _merge_setting(values, _setting_line(pair), pair)
    try:
        config = build(REFINERS[name].config, values, f"{name}.")
    except ValueError as error:
        fail(f"--refiner-setting: {error}")
    model_path = values.get("model_path")
    if isinstance(model_path, str) and not Path(model_path).is_file():
        fail(f"--refiner-setting model_path={model_path}: no such file")
    return config


def _setting_line(pair: str) -> dict[str, Any]:
    """``KEY=VALUE`` as the TOML line ``KEY = VALUE`` reads it (see :func:`refiner_config`)."""
    key, equals, text = (part.strip() for part in pair.partition("="))
    if not equals or not key or not text or "\n" in pair:
        fail(f"--refiner-setting {pair!r}: write one KEY=VALUE (e.g. centre=true)")
    try:
        return tomllib.loads(f"{key} = {text}")
    except tomllib.TOMLDecodeError as error:
        if text[0] in "\"'[{":
            fail(f"--refiner-setting {pair!r}: {text} is no TOML value ({error})")
    try:
        return tomllib.loads(f"{key} = {json.dumps(text)}")  # a bare word: the text itself
    except tomllib.TOMLDecodeError:
        fail(f"--refiner-setting {pair!r}: {key!r} is no setting name")


def _merge_setting(values: dict[str, Any], setting: dict[str, Any], pair: str) -> None:
    """Put ``setting`` (one pair's, perhaps nested) into ``values``; a setting given twice ends the command."""
    for key, value in setting.items():
        if isinstance(value, dict) and isinstance(values.get(key), dict):
            _merge_setting(values[key], value, pair)
        elif key in values:
            fail(f"--refiner-setting {pair!r}: {key} is given twice")
        else:
            values[key] = value


FallbackOpt = Annotated[
    bool,
    typer.Option(
        "--fallback",
        help="Where the published checks leave no candidate, propose best-effort ones (provenance 'fallback').",
    ),
]


def fail(error: Exception | str) -> NoReturn:
    """End the command: one line ``error: …`` on stderr, exit status 2."""
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def as_option(error: Exception, given: Mapping[str, object]) -> str:
    """A settings refusal that names a setting first (``budget 50: …``, ``mass_kg 0: …``), written as the command
    line's option (``--budget 50: …``, ``--mass-kg 0: …``) where ``given`` holds that setting with a value the user
    gave (not None); any other message as it is."""
    message = str(error)
    for name, value in given.items():
        if value is not None and message.startswith(f"{name} "):
            return f"--{name.replace('_', '-')}{message[len(name) :]}"
    return message


def stdout_has_no_reader() -> bool:
    """Whether standard output is a pipe whose reader has gone (``| head`` after its lines); True where that
    cannot be told (no file descriptor, as under a test's runner, or no ``poll``)."""
    try:
        descriptor = sys.stdout.fileno()
        poller = select.poll()
    except (AttributeError, OSError, ValueError):
        return True
    poller.register(descriptor, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal: progress bars are drawn only there (a log file gets no bar)."""
    return sys.stderr.isatty()


@contextlib.contextmanager
def refinement_progress(budget: int, unit: str, disable: bool) -> Iterator[Callable[[str, Any], None] | None]:
    """A progress bar on stderr for one refinement, as the session's ``progress`` callback: its stage, the
    search's simulated ``unit`` of ``budget``, and the best grasp so far; gone once the block ends. None (no
    callback) where ``disable`` or stderr is no terminal."""
    if disable or not stderr_is_terminal():
        yield None
        return
    from tqdm import tqdm

    from grasprefine.logs import above_bars

    # Elapsed time only: a forecast against the whole budget misleads, since most searches stop well before it.
    searching = f"{{desc}}: {{n_fmt}}/{{total_fmt}} {unit} [{{elapsed}}]{{postfix}}"
    searched = f"{{desc}} after {{n_fmt}}/{{total_fmt}} {unit} of search [{{elapsed}}]{{postfix}}"
    bar = tqdm(total=budget, desc="search", bar_format=searching, leave=False, file=sys.stderr)
    with bar, above_bars():

        def show(stage: str, session: Any) -> None:
            if session.best is not None:
                met = ", stop rule met" if session.solved else ""
                bar.set_postfix_str(f"best {session.best.score:+.3f}{met}", refresh=False)
            bar.update(min(session.trials_used, budget) - bar.n)  # drawn at most every 0.1 s
            if stage != bar.desc:  # the finish and the verification: drawn at once
                bar.bar_format = searched
                bar.set_description_str(stage)

        yield show


def command(function: Callable[..., None]) -> Callable[..., None]:
    """A command whose library errors (and missing files) end as one ``error:`` line, exit status 2."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> None:
        try:
            function(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except BrokenPipeError as error:
            if not stdout_has_no_reader():  # another pipe broke: an error like any other
                fail(error)
            raise  # the output's reader went away (``| head``): typer's command line ends quietly, status 1
        except (GraspRefineError, ValueError, OSError, RuntimeError) as error:
            fail(error)

    return wrapper


def emit(as_json: bool, payload: dict[str, Any], lines: Callable[[], list[str]]) -> None:
    """Print ``payload`` as one JSON object, or the text lines."""
    if as_json:
        typer.echo(json.dumps(payload))
    else:
        for line in lines():
            typer.echo(line)


def checked_objective(name: str) -> str:
    """The name given to ``--objective``, checked against the registry."""
    if name not in OBJECTIVES:
        fail(f"--objective {name!r}: choose one of {names_of(OBJECTIVES)}")
    return name


def world_objective(name: str | None, world: str) -> str:
    """The objective named by ``--objective``, checked, or where none is, the one ``world`` judges by."""
    return WORLDS[world].objective if name is None else checked_objective(name)


def objective_of(name: str, trials: int, stop_score: float = DEFAULTS.stop_score) -> Objective:
    """The objective named ``name`` (:func:`world_objective`) judging by ``trials`` per grasp (N), with the run's
    default settings of that objective (``robust``: :class:`~grasprefine.objectives.RobustConfig`)."""
    return make_objective(checked_objective(name), DEFAULTS.objective_settings.get(name), trials, stop_score)


def checked_world(name: str) -> str:
    """The world named by ``--world``."""
    if name not in WORLDS:
        fail(f"--world {name!r}: choose one of {names_of(WORLDS)}")
    return name


def labeler_config(fallback: bool) -> LabelerConfig:
    """The default labeller, with its fallback candidates on when asked for."""
    return dataclasses.replace(DEFAULTS.labeler, fallback=fallback)


def checked_robot(name: str) -> str:
    """The robot named by ``--robot``."""
    if name not in ROBOTS:
        fail(f"--robot {name!r}: choose one of {names_of(ROBOTS)}")
    return name


def checked_engine(name: str) -> str:
    """The engine named by ``--engine``."""
    if name not in ENGINES:
        fail(f"--engine {name!r}: choose one of {names_of(ENGINES)}")
    return name


def gripper_config(name: str, grip_force: float | None = None) -> GripperConfig:
    """The datasheet settings of the gripper named by ``--gripper``, squeezing with ``--grip-force`` newtons
    (None: its datasheet default), which must be within its datasheet range."""
    if name not in GRIPPERS:
        fail(f"--gripper {name!r}: choose one of {names_of(GRIPPERS)}")
    return with_grip_force(GRIPPERS[name].config, grip_force)


def with_grip_force(config: GripperConfig, grip_force: float | None) -> GripperConfig:
    """``config`` squeezing with ``--grip-force`` newtons (None: as it is), which must be within the datasheet
    range of its gripper (a known one)."""
    if grip_force is None:
        return config
    try:
        squeezed = dataclasses.replace(config, grip_force=grip_force)  # a force of 0 or less is refused here
        check_grip_force(GRIPPERS[config.model], squeezed)
    except ValueError as error:
        fail(as_option(error, {"grip_force": grip_force}))
    return squeezed


def sim_config(
    backend: str,
    world: str,
    robot: str = DEFAULTS.sim.robot,
    engine: str = DEFAULTS.sim.engine,
    gripper: str = DEFAULTS.sim.gripper.model,
    grip_force: float | None = None,
):
    """The simulator settings of ``--camera-backend``, ``--world``, ``--robot``, ``--engine``, ``--gripper`` and
    ``--grip-force``; an arm holds the gripper at its hand's length (``mount.tcp_offset``)."""
    from grasprefine.sim import ArmMount, CameraConfig, SimConfig

    hand = gripper_config(gripper, grip_force)
    return SimConfig(
        camera=CameraConfig(backend=backend),
        robot=checked_robot(robot),
        world=checked_world(world),
        engine=checked_engine(engine),
        gripper=hand,
        mount=ArmMount(tcp_offset=hand.hand_length),
    )


def _option(name: str, annotation: Any, default: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)


SIMULATION_OPTIONS = (
    _option("world", WorldOpt, COMMAND_WORLD),
    _option("engine", EngineOpt, DEFAULTS.sim.engine),
    _option("gripper", GripperOpt, DEFAULTS.sim.gripper.model),
    _option("grip_force", GripForceOpt, None),
    _option("camera_backend", BackendOpt, "auto"),
)
"""The options every command that simulates takes, in the order its help lists them (:func:`simulated`)."""
ROBOT_OPTION = _option("robot", RobotOpt, DEFAULTS.sim.robot)


def simulated(*, robot: bool = False) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Give a command the options that choose its simulation (:data:`SIMULATION_OPTIONS`, and ``--robot`` with
    ``robot``) and call it with the settings they make, checked (:func:`sim_config`), as ``simulation``."""

    def decorate(function: Callable[..., None]) -> Callable[..., None]:
        options = (*SIMULATION_OPTIONS, *((ROBOT_OPTION,) if robot else ()))
        own = inspect.signature(function, eval_str=True)
        kept = [p for name, p in own.parameters.items() if name != "simulation"]

        @functools.wraps(function)
        def with_simulation(*args: Any, **kwargs: Any) -> None:
            chosen = {option.name: kwargs.pop(option.name) for option in options}
            backend, world = chosen.pop("camera_backend"), chosen.pop("world")
            function(*args, simulation=sim_config(backend, world, **chosen), **kwargs)

        parameters = [*kept, *options]
        with_simulation.__signature__ = own.replace(parameters=parameters)  # type: ignore[attr-defined]
        with_simulation.__annotations__ = {p.name: p.annotation for p in parameters}
        return with_simulation

    return decorate


def folder_name(spec: str) -> str:
    """A folder name for an object: a mesh file's stem, or the specification with ':' replaced."""
    return Path(spec).stem if Path(spec).expanduser().is_file() else spec.replace(":", "_")


def default_folder(command: str, simulation: SimConfig, name: str) -> Path:
    """Where ``command`` writes for ``name`` without ``--out``: ``runs/COMMAND/WORLD/NAME``, the world followed
    by the engine where it is not MuJoCo, so that a result in one world never overwrites another's."""
    world = simulation.world if simulation.engine == "mujoco" else f"{simulation.world}-{simulation.engine}"
    return Path("runs") / command / world / name
