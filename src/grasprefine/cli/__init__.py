"""Command-line front end: ``grasprefine render | grasp | label | evaluate | refine | plan | serve | run |
report | robustness | transfer | export | demo | dataset | train``.

Thin by design: it parses options, calls the library and prints. Every flag name has one meaning across
commands:

* ``--out``: the folder a command writes into (never a file);
* ``--seed``: the seed of the trial perturbations (in ``run``/``demo`` the run's seed, which is also the trial
  seed; in ``robustness`` the seed of its larger perturbations); ``--refiner-seed``: a refiner's own randomness;
* ``--workers``: worker processes; ``--threads``: threads inside this process;
* ``--json``: print one JSON object (the keys are listed in the README) instead of text.

Bad input (a missing file or folder, an unusable object, a wrong option value) ends every command alike: one
line ``error: …`` on stderr naming the input and the problem, exit status 2. ``run`` and ``demo`` exit with
status 1 when the run finished but objects or refinements errored (the final line says how many).

The commands live in one module per group (:mod:`~grasprefine.cli.grasps`, :mod:`~grasprefine.cli.runs`,
:mod:`~grasprefine.cli.planning`, :mod:`~grasprefine.cli.fidelity`, :mod:`~grasprefine.cli.learning`) and are
registered here the first time the command line needs them; ``grasprefine --version`` needs none, so it loads
neither them nor the libraries they import (MuJoCo, PyTorch, the pipeline).
"""

from __future__ import annotations

import sys
from collections.abc import MutableMapping
from typing import Annotated, Any

import typer
import typer.main
from typer.core import TyperCommand, TyperGroup


class _CommandsOnDemand(TyperGroup):
    """The top-level group, whose commands are registered and built when they are first looked up (to run one,
    or to list them in the help), not when the group is made, so that an eager option such as ``--version``
    runs without importing them."""

    @property
    def commands(self) -> MutableMapping[str, TyperCommand | TyperGroup]:
        """The commands by name, in the order the help lists them."""
        if not self._commands:
            _register_commands()
            self._commands = typer.main.get_group(app).commands
        return self._commands

    @commands.setter
    def commands(self, commands: MutableMapping[str, TyperCommand | TyperGroup]) -> None:
        self._commands = commands

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        """Run the command line; standalone, a usage error (an unknown or missing option, a value of the wrong
        type, an extra argument) ends it like every bad input: one line ``error: …`` on stderr, exit status 2."""
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except typer.Abort:
            typer.echo("Aborted!", err=True)
            sys.exit(1)
        except typer.TyperException as error:  # typer's usage errors (its click's, since typer 0.26)
            message = error.format_message()
            if message:  # empty for a group given no command: typer has printed its help
                where = f" (see {error.ctx.command_path} --help)" if getattr(error, "ctx", None) else ""
                typer.echo(f"error: {message}{where}", err=True)
            sys.exit(error.exit_code)
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(
    cls=_CommandsOnDemand,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="grasprefine: propose parallel-jaw grasps from an overhead image, test them in MuJoCo, refine failures.",
)


def _print_versions(value: bool) -> None:
    if value:
        from grasprefine.versions import versions_text

        typer.echo(versions_text())
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_versions,
            is_eager=True,
            help="Print the versions of grasprefine, mujoco, torch, numpy and pybullet, and exit.",
        ),
    ] = False,
) -> None:
    """Options before any command (the app's help text is the one given to ``typer.Typer``)."""


def _register_commands() -> None:
    """Register every command on :data:`app` (once), in the order the help lists them."""
    if app.registered_commands:
        return
    from grasprefine.cli import fidelity, grasps, learning, planning, runs

    for function in (
        grasps.render,
        grasps.grasp,
        grasps.label,
        grasps.evaluate,
        grasps.refine,
        planning.plan,
        planning.serve,
        runs.run,
        runs.report,
        fidelity.robustness,
        fidelity.transfer,
        fidelity.export,
        runs.demo,
        learning.train,
    ):
        app.command()(function)
    dataset = typer.Typer(
        no_args_is_help=True,
        help="Datasets: fetch object meshes (pinned, checksummed); build grasp datasets to learn from.",
    )
    dataset.command("fetch")(learning.dataset_fetch)
    dataset.command("grasps")(learning.dataset_grasps)
    app.add_typer(dataset, name="dataset")


def main() -> None:
    """Entry point for ``python -m grasprefine``."""
    app(prog_name="grasprefine")
