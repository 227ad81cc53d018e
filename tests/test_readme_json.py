"""The README's table of the keys each command's ``--json`` prints, checked against what the commands print.

A row's keys cell reads: top-level keys in backticks; parentheses hold what is inside an entry (left out here);
clauses after ``;`` are ``with `OPTION` also `key`, …`` (keys only that option adds; upper-case words of the
option are placeholders) or ``or … `key`, …`` (the whole object printed in another case).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import click
import pytest
import typer.main
from helpers import DEXNET_KIT
from typer.core import TyperGroup
from typer.testing import CliRunner

from grasprefine.cli import app

README = Path(__file__).resolve().parents[1] / "README.md"
TABLE_INTRO = "`--json` prints one object with these keys"
CUBE = "box:0.04x0.04x0.04"
GRASPS = ["--urdfs", "0:1", "--object", "urdfs:700", "--candidates", "1", "--grasps", "2", "--workers", "1"]
GRASPS += ["--world", "paper"]
"""The objects and sizes of the small grasp dataset."""

runner = CliRunner()


@dataclass(frozen=True)
class Documented:
    """The keys a README row documents for one command."""

    keys: frozenset[str]
    added: tuple[tuple[tuple[str, ...], frozenset[str]], ...] = ()
    """(the option's words, the keys it adds)."""
    alternatives: tuple[frozenset[str], ...] = ()

    def expected(self, args: list[str], alternative: int | None = None) -> frozenset[str]:
        """The keys printed for ``args``: the alternative object given, or the keys with those the options add."""
        if alternative is not None:
            return self.alternatives[alternative]
        keys = set(self.keys)
        for words, added in self.added:
            if _given(words, args):
                keys |= added
        return frozenset(keys)


def _given(words: tuple[str, ...], args: list[str]) -> bool:
    """Whether ``args`` hold the option's words in a row (an upper-case word, e.g. ``K``, stands for any value)."""
    return any(
        all(word.isupper() or arg == word for word, arg in zip(words, args[start:], strict=False))
        for start in range(len(args) - len(words) + 1)
    )


def _top_level(cell: str) -> str:
    """The cell without what stands in parentheses (nested ones included)."""
    depth, kept = 0, []
    for char in cell:
        depth += char == "("
        if depth == 0:
            kept.append(char)
        depth -= char == ")" and depth > 0
    return "".join(kept)


def _parse_cell(cell: str) -> Documented:
    keys: set[str] = set()
    added, alternatives = [], []
    for clause in _top_level(cell).split(";"):
        names = re.findall(r"`([^`]+)`", clause)
        if clause.strip().startswith("with "):
            added.append((tuple(names[0].split()), frozenset(names[1:])))
        elif clause.strip().startswith("or"):
            alternatives.append(frozenset(names))
        else:
            keys.update(names)
    return Documented(frozenset(keys), tuple(added), tuple(alternatives))


def readme_keys() -> dict[str, Documented]:
    """Command (``dataset fetch`` for a subcommand) → the keys its README row documents."""
    lines = README.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(TABLE_INTRO))
    header = next(i for i in range(start, len(lines)) if lines[i].startswith("| command | keys |"))
    documented = {}
    for line in lines[header + 2 :]:
        if not line.startswith("|"):
            break
        commands, cell = (part.strip() for part in line.strip().strip("|").split("|", 1))
        for command in re.findall(r"`([^`]+)`", commands):
            documented[command] = _parse_cell(cell)
    return documented


def _commands(group: click.Command, prefix: str = "") -> set[str]:
    """The names of the commands under ``group``, a subcommand as ``group subcommand``."""
    if not isinstance(group, TyperGroup):
        return {prefix.strip()}
    return set().union(*(_commands(group.commands[name], f"{prefix} {name}") for name in group.commands))


def test_the_table_documents_every_command():
    assert sorted(readme_keys()) == sorted(_commands(typer.main.get_command(app)))


def test_the_table_parses_options_and_alternatives():
    grasp = readme_keys()["grasp"]
    assert {"object", "trials", "video"} <= grasp.keys and "outcome" not in grasp.keys
    assert grasp.added == ((("--robust", "K"), frozenset({"robust"})),)
    assert grasp.expected(["grasp", CUBE, "--robust", "3"]) == grasp.keys | {"robust"}
    assert grasp.expected(["grasp", CUBE], alternative=0) == {"object", "excluded", "min_width_m", "max_opening_m"}
    assert not _given(("--objective", "robust"), ["--objective", "paper"])


REFINE = [
    "refine",
    "--world",
    "paper",
    CUBE,
    "--rect",
    "320",
    "240",
    "90",
    "40",
    "--refiner",
    "random",
    "--budget",
    "3",
]
RUN = ["run", "--world", "paper", "--objects", "1", "--refiners", "random", "--budget", "6", "--workers", "1"]
"""A refinement and a run in the paper world, the quickest."""

CASES = {
    "render": (["render", CUBE, "--out", "{out}/render"], None),
    "grasp": (["grasp", "--world", "paper", CUBE, "--rect", "320", "240", "0", "70", "--trials", "1"], None),
    "grasp --robust": (
        ["grasp", "--world", "paper", CUBE, "--rect", "320", "240", "0", "70", "--trials", "1", "--robust", "2"],
        None,
    ),
    "grasp, too wide": (["grasp", "box:0.15x0.15x0.05", "--rect", "320", "240", "0", "90"], 0),
    "label": (["label", CUBE, "--out", "{out}/label"], None),
    "evaluate": (
        ["evaluate", "--world", "paper", CUBE, "--trials", "1", "--threads", "1", "--out", "{out}/evaluate"],
        None,
    ),
    "refine": (REFINE, None),
    "refine --out": ([*REFINE, "--out", "{out}"], None),
    "run": ([*RUN, "--out", "{out}/run"], None),
    "report": (["report", "{run}"], None),
    "robustness": (["robustness", "{run}", "--samples", "1"], None),
    "transfer": (["transfer", "{run}"], None),
    "export": (["export", "{run}", "--out", "{out}"], None),
    "dataset grasps": (["dataset", "grasps", "--out", "{data}", *GRASPS], None),
    "train": (["train", "--data", "{data}", "--out", "{out}/model", "--epochs", "1"], None),
    "plan": (
        [
            *("plan", "--depth", "{capture}/depth.npy", "--camera", "{capture}/camera.json", "--world", "paper"),
            *("--budget", "0", "--top", "1", "--out", "{out}/plan"),
        ],
        None,
    ),
}
"""Case → (the command's arguments, the alternative object it prints, if one): ``{out}`` stands for a folder of
its own, ``{run}`` for a finished run, ``{data}`` for a small grasp dataset (``dataset grasps`` resumes it),
``{capture}`` for the cube's rendering written as a capture (``render``'s depth and camera files)."""


@pytest.fixture(scope="module")
def grasp_dataset(tmp_path_factory) -> Path:
    """A grasp dataset of one train and one val object, a candidate each, two grasps per candidate."""
    folder = tmp_path_factory.mktemp("grasp_dataset")
    result = runner.invoke(app, ["dataset", "grasps", "--out", str(folder), *GRASPS])
    assert result.exit_code == 0, result.output
    return folder


@pytest.fixture(scope="module")
def cube_capture(tmp_path_factory) -> Path:
    """The cube's overhead rendering, whose depth.npy and camera.json are a capture ``plan`` reads."""
    folder = tmp_path_factory.mktemp("capture")
    result = runner.invoke(app, ["render", CUBE, "--out", str(folder)])
    assert result.exit_code == 0, result.output
    return folder


@pytest.mark.parametrize("case", CASES)
def test_json_keys_are_the_documented_ones(case, tmp_path, small_run, request):
    template, alternative = CASES[case]
    data = request.getfixturevalue("grasp_dataset") if "{data}" in template else None
    capture = request.getfixturevalue("cube_capture") if any("{capture}" in arg for arg in template) else None
    args = [arg.format(out=tmp_path, run=small_run, data=data, capture=capture) for arg in template]
    command = " ".join(args[:2]) if args[0] == "dataset" else args[0]
    documented = readme_keys()
    assert command in documented, f"README.md's key table has no row for `{command}`"
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code in ((0, 1) if command == "run" else (0,)), result.output
    printed = set(json.loads(result.stdout))
    expected = documented[command].expected(args, alternative)
    missing, extra = sorted(expected - printed), sorted(printed - expected)
    assert not missing and not extra, (
        f"`{command} --json` ({case}): documented in README.md but not printed: {missing}; "
        f"printed but not documented: {extra}"
    )


@pytest.mark.skipif(not DEXNET_KIT.is_dir(), reason="no offline copy of the Dex-Net KIT meshes")
def test_dataset_fetch_json_keys_are_the_documented_ones(tmp_path):
    args = ["dataset", "fetch", "dexnet_kit", "--from", str(DEXNET_KIT), "--out", str(tmp_path)]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    assert set(json.loads(result.stdout)) == readme_keys()["dataset fetch"].expected(args)
