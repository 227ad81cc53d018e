"""Damaged run folders: every command that reads one ends with one line naming the file and the problem, exit
status 2, and leaves every file of the folder as it was. A run folder of the previous schema version is upgraded
in place by the first command that opens it."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import pytest
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.pipeline import RunFolderError, open_run
from grasprefine.store import RefinementRow, ResultsFileError, ResultStore, TransferRow, check_results_file


def _not_a_database(folder: Path) -> str:
    (folder / "results.sqlite").write_bytes(b"these are not the results you are looking for\n" * 50)
    return "results.sqlite: damaged, or not an SQLite database (SQLite: file is not a database)"


def _truncated(folder: Path) -> str:
    path = folder / "results.sqlite"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    return "results.sqlite: damaged"


def _execute(path: Path, statement: str) -> None:
    """Run one SQL statement on the database at ``path`` (created if missing) and commit it."""
    with sqlite3.connect(path) as db:
        db.execute(statement)
    db.close()


def _other_schema_version(folder: Path) -> str:
    _execute(folder / "results.sqlite", "UPDATE meta SET value = '2' WHERE key = 'schema_version'")
    return "results.sqlite: results schema version 2, this grasprefine reads 6 (and upgrades 3, 4 and 5)"


def _another_programs_database(folder: Path) -> str:
    (folder / "results.sqlite").unlink()
    _execute(folder / "results.sqlite", "CREATE TABLE photos (name TEXT)")
    return "results.sqlite: not a grasprefine results database (its tables: photos)"


def _config_missing(folder: Path) -> str:
    (folder / "config.json").unlink()
    return "config.json: missing"


def _config_a_folder(folder: Path) -> str:
    (folder / "config.json").unlink()
    (folder / "config.json").mkdir()
    return "config.json: unreadable (Is a directory)"


def _config_not_text(folder: Path) -> str:
    (folder / "config.json").write_bytes(b"\xff\xfe{\x00")
    return "config.json: unreadable ("


def _config_not_json(folder: Path) -> str:
    (folder / "config.json").write_text('{"objects": 2,')
    return "config.json: not valid JSON (Expecting property name"


DAMAGES = {
    "not a database": _not_a_database,
    "truncated database": _truncated,
    "other schema version": _other_schema_version,
    "another program's database": _another_programs_database,
    "config.json missing": _config_missing,
    "config.json a folder": _config_a_folder,
    "config.json not text": _config_not_text,
    "config.json not JSON": _config_not_json,
}
"""What can be wrong with a run folder → a function that does it to a copy and returns the start of the
expected message after the folder's path."""

COMMANDS = {
    "report": ["report", "{run}"],
    "report --compare": ["report", "{good}", "--compare", "{run}"],
    "robustness": ["robustness", "{run}", "--samples", "1"],
    "transfer": ["transfer", "{run}"],
    "export": ["export", "{run}", "--frame", "robot"],
    "run (resume)": [
        *("run", "--out", "{run}", "--objects", "2", "--refiners", "cem"),
        *("--refine", "failed", "--budget", "30", "--workers", "1", "--world", "paper"),
    ],
}
"""Every command that reads a run folder, with ``{run}`` the damaged folder (``{good}`` an intact one)."""


def _contents(folder: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def damaged_folders(small_run, tmp_path_factory) -> dict[str, tuple[Path, str]]:
    """A copy of the small run per damage, damaged, with the expected message."""
    root = tmp_path_factory.mktemp("damaged")
    folders = {}
    for name, damage in DAMAGES.items():
        folder = root / name.replace(" ", "_").replace("'", "")
        shutil.copytree(small_run, folder)
        folders[name] = (folder, damage(folder))
    return folders


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("command", COMMANDS)
def test_a_damaged_run_folder_is_one_error_line_and_is_left_as_it_was(damaged_folders, small_run, command, damage):
    folder, expected = damaged_folders[damage]
    before = _contents(folder)
    args = [a.format(run=folder, good=small_run) for a in COMMANDS[command]]
    result = CliRunner().invoke(app, args)
    lines = result.output.strip().splitlines()
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith(f"error: {folder}/{expected}"), result.output
    assert _contents(folder) == before


def test_the_check_reads_a_good_run_and_an_empty_database_and_writes_nothing(small_run, tmp_path):
    before = _contents(small_run)
    assert check_results_file(small_run / "results.sqlite") and _contents(small_run) == before
    empty = tmp_path / "results.sqlite"
    empty.touch()  # a 0-byte file is an empty database: a new run may fill it
    assert not check_results_file(empty) and empty.stat().st_size == 0
    ResultStore(empty).close()
    assert check_results_file(empty)


def test_a_new_run_refuses_a_damaged_database_before_writing_anything(tmp_path):
    (tmp_path / "results.sqlite").write_text("not a database")
    with pytest.raises(ResultsFileError, match="not an SQLite database"):
        ResultStore(tmp_path / "results.sqlite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]
    (tmp_path / "results.sqlite").write_bytes(b"")
    with pytest.raises(RunFolderError, match="an empty database, not a run's results"):
        open_run(tmp_path)
    assert (tmp_path / "results.sqlite").stat().st_size == 0


def test_a_run_killed_with_its_write_ahead_log_is_read_whole_and_the_check_leaves_the_log(small_run, tmp_path):
    # A writer holds the database while its files are copied: the copy is a run killed before a checkpoint,
    # with its last transaction only in results.sqlite-wal.
    live, killed = tmp_path / "live", tmp_path / "killed"
    shutil.copytree(small_run, live)
    writer = sqlite3.connect(live / "results.sqlite")
    writer.execute("PRAGMA wal_autocheckpoint = 0")
    with writer:
        writer.execute("INSERT INTO meta (key, value) VALUES ('probe', 'only in the log')")
    shutil.copytree(live, killed)
    writer.close()
    assert (killed / "results.sqlite-wal").stat().st_size > 0
    before = _contents(killed)
    assert check_results_file(killed / "results.sqlite")
    after = _contents(killed)
    after.pop("results.sqlite-shm"), before.pop("results.sqlite-shm")  # SQLite's index of the log, any reader's
    assert after == before  # the database, its log and config.json as they were
    with open_run(killed) as run:
        assert run.store.meta("probe") == "only in the log"
    result = CliRunner().invoke(app, ["report", str(killed)])
    assert result.exit_code == 0, result.output


def test_a_new_database_gets_its_tables_and_its_schema_version_in_one_transaction(tmp_path, monkeypatch):
    statements = []
    real_connect = sqlite3.connect

    def traced(*args, **kwargs):
        connection = real_connect(*args, **kwargs)
        connection.set_trace_callback(statements.append)
        return connection

    monkeypatch.setattr("grasprefine.store.sqlite3.connect", traced)
    ResultStore(tmp_path / "results.sqlite").close()
    begin = next(i for i, s in enumerate(statements) if s.strip().upper().startswith("BEGIN"))
    commit = next(i for i, s in enumerate(statements) if s.strip().upper().startswith("COMMIT"))
    inside = " ".join(statements[begin:commit])
    assert "CREATE TABLE IF NOT EXISTS objects" in inside and "'schema_version'" in inside
    assert not any("CREATE TABLE" in s for s in statements[:begin])


def test_a_version_3_run_folder_is_upgraded_by_the_first_command_that_opens_it(small_run, tmp_path):
    folder = tmp_path / "v3"
    shutil.copytree(small_run, folder)
    with open_run(folder) as run:
        refinements = run.store.read(RefinementRow)
    results = folder / "results.sqlite"
    for table, renamed in {
        "refinements": {"verify_ci_low": "verify_low", "verify_ci_high": "verify_high"},
        "robustness": {"p": "probability", "ci_low": "low", "ci_high": "high"},
        "transfer": {"samples": "trials", "holds": "success"},
    }.items():
        for new, old in renamed.items():
            _execute(results, f"ALTER TABLE {table} RENAME COLUMN {new} TO {old}")
    _execute(results, "UPDATE transfer SET grasp = 'best' WHERE grasp = 'refined'")  # rows another test wrote
    refinement = refinements[0]
    _execute(
        results,
        "INSERT OR REPLACE INTO transfer (object, refiner, grasp, engine, mujoco_success, successes, trials, success, "
        f"outcomes) VALUES ('{refinement.object}', '{refinement.refiner}', 'best', 'pybullet', 0, 3, 3, 1, '[]')",
    )
    _execute(results, "UPDATE meta SET value = '3' WHERE key = 'schema_version'")
    result = CliRunner().invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    with open_run(folder) as run:
        assert run.store.meta("schema_version") == "6" and run.store.read(RefinementRow) == refinements
        transfer = {(r.object, r.refiner, r.grasp, r.engine): r for r in run.store.read(TransferRow)}
    checked = transfer[(refinement.object, refinement.refiner, "refined", "pybullet")]
    assert (checked.samples, checked.successes, checked.holds) == (3, 3, True)
    assert {grasp for _, _, grasp, _ in transfer} <= {"start", "refined"}
