"""The results database defined by its typed rows: the tables they generate, rows stored and read by column name,
a refinement result's row, and the in-place upgrade of a schema-version-3 database."""

from __future__ import annotations

import dataclasses
import json
import sqlite3
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import pytest

from grasprefine.evaluation import ObjectClass
from grasprefine.store import (
    ADDED,
    SCHEMA_VERSION,
    TABLES,
    ObjectRecord,
    ObjectRow,
    RefinementRow,
    ResultsFileError,
    ResultStore,
    RobustnessRow,
    Row,
    TransferRow,
    TrialRow,
    check_results_file,
    columns,
)
from grasprefine.types import GraspRect

V3_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS objects (
    name TEXT PRIMARY KEY, position INTEGER NOT NULL, class TEXT NOT NULL, reason TEXT NOT NULL,
    min_width_m REAL, candidates INTEGER NOT NULL, seconds_setup REAL, seconds_label REAL,
    seconds_trials REAL, seconds_refine REAL, image_png BLOB, finished_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS candidates (
    object TEXT NOT NULL REFERENCES objects(name), idx INTEGER NOT NULL, x REAL, y REAL, theta REAL, w REAL,
    features TEXT NOT NULL, success INTEGER NOT NULL, score REAL NOT NULL, robust_samples INTEGER,
    robust_successes INTEGER, robust_p REAL, robust_mean_score REAL, PRIMARY KEY (object, idx)
);
CREATE TABLE IF NOT EXISTS trials (
    object TEXT NOT NULL, candidate INTEGER NOT NULL, trial INTEGER NOT NULL, success INTEGER NOT NULL,
    outcome TEXT NOT NULL, rotation_deg REAL NOT NULL, score REAL NOT NULL, lift_m REAL NOT NULL, sim_error TEXT,
    PRIMARY KEY (object, candidate, trial)
);
CREATE TABLE IF NOT EXISTS refinements (
    object TEXT NOT NULL, refiner TEXT NOT NULL,
    start_x REAL, start_y REAL, start_theta REAL, start_w REAL, best_x REAL, best_y REAL, best_theta REAL,
    best_w REAL, start_score REAL, best_score REAL, solved INTEGER NOT NULL, verified_success INTEGER NOT NULL,
    verified_score REAL, trials_used INTEGER NOT NULL, trials_to_first_success INTEGER, evaluations INTEGER,
    cache_hits INTEGER, wall_s REAL, episode_rewards TEXT NOT NULL, episode_series TEXT NOT NULL,
    objective TEXT NOT NULL, centre_trials_used INTEGER NOT NULL, verify_samples INTEGER, verify_successes INTEGER,
    verify_p REAL, verify_low REAL, verify_high REAL, PRIMARY KEY (object, refiner)
);
CREATE TABLE IF NOT EXISTS refinement_errors (
    object TEXT NOT NULL, refiner TEXT NOT NULL, error TEXT NOT NULL, PRIMARY KEY (object, refiner)
);
CREATE TABLE IF NOT EXISTS robustness (
    object TEXT NOT NULL, grasp TEXT NOT NULL, x REAL, y REAL, theta REAL, w REAL, samples INTEGER NOT NULL,
    successes INTEGER NOT NULL, probability REAL NOT NULL, low REAL NOT NULL, high REAL NOT NULL,
    seed INTEGER NOT NULL, PRIMARY KEY (object, grasp)
);
CREATE TABLE IF NOT EXISTS transfer (
    object TEXT NOT NULL, refiner TEXT NOT NULL, grasp TEXT NOT NULL, engine TEXT NOT NULL,
    mujoco_success INTEGER NOT NULL, successes INTEGER NOT NULL, trials INTEGER NOT NULL, success INTEGER NOT NULL,
    outcomes TEXT NOT NULL, PRIMARY KEY (object, refiner, grasp, engine)
);
CREATE TABLE IF NOT EXISTS views (
    object TEXT PRIMARY KEY, camera TEXT NOT NULL, arrays_npz BLOB NOT NULL, settings_digest TEXT NOT NULL,
    matches_run_image INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS verification_trials (
    object TEXT NOT NULL, refiner TEXT NOT NULL, trial INTEGER NOT NULL, success INTEGER NOT NULL,
    outcome TEXT NOT NULL, rotation_deg REAL NOT NULL, score REAL NOT NULL, PRIMARY KEY (object, refiner, trial)
);
"""
"""The tables of schema version 3, copied from the store that wrote them (a fixture of the old version)."""

RENAMED = {
    "refinements": {"verify_low": "verify_ci_low", "verify_high": "verify_ci_high"},
    "robustness": {"probability": "p", "low": "ci_low", "high": "ci_high"},
    "transfer": {"trials": "samples", "success": "holds"},
}
"""Version 4's names of the columns version 3 named otherwise."""

NOT_NULL_NOW = {
    "meta": {"key"},
    "objects": {"name"},
    "views": {"object"},
    "candidates": {"x", "y", "theta", "w"},
    "robustness": {"x", "y", "theta", "w"},
    "refinements": {
        *(f"{prefix}{k}" for prefix in ("start_", "best_") for k in ("x", "y", "theta", "w")),
        *("start_score", "best_score", "evaluations", "cache_hits", "wall_s"),
    },
}
"""Columns version 3 let be NULL that version 4 makes NOT NULL: their rows' type hints admit no None (and
version 3 never stored NULL in them)."""


def _outcomes(successes: int) -> tuple[str, ...]:
    return ("lifted_stable",) * successes + ("no_lift",) * (3 - successes)


def _v3_database(path: Path) -> None:
    """A version-3 database as its ResultStore made it, with one refinement, robustness row and two transfer
    rows (the start and the refined grasp), inserted by position as that version did."""
    db = sqlite3.connect(path)
    db.execute("PRAGMA journal_mode=WAL")
    db.executescript(
        f"BEGIN; {V3_SCHEMA} INSERT INTO meta (key, value) VALUES ('schema_version', '3'), "
        "('created', '2024-01-01T00:00:00+00:00'); COMMIT;"
    )
    series = '{"episode_td_losses": [null, 0.5], "episode_epsilons": [1.0, 0.9]}'
    with db:
        db.execute(
            "INSERT INTO objects VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            ("a", 0, "ungraspable_geometry", "", 0.03, 1, 0.5, 0.1, 0.2, 3.0, None, "2024-01-01T00:00:01+00:00"),
        )
        db.execute(
            f"INSERT INTO refinements VALUES ({', '.join('?' * 29)})",
            (
                *("a", "cem", 300.0, 200.0, 0.0, 40.0, 302.0, 201.0, 5.0, 42.0, -1.0, 0.9, 1, 1, 0.85),
                *(30, 12, 10, 2, 1.5, "[0.1, 0.2]", series, "robust", 20, 50, 47, 0.94, 0.84, 0.98),
            ),
        )
        db.execute(
            f"INSERT INTO robustness VALUES ({', '.join('?' * 12)})",
            ("a", "refined:cem", 302.0, 201.0, 5.0, 42.0, 20, 17, 0.85, 0.64, 0.95, 7),
        )
        for grasp, successes in (("start", 0), ("best", 2)):
            db.execute(
                f"INSERT INTO transfer VALUES ({', '.join('?' * 9)})",
                ("a", "cem", grasp, "pybullet", grasp == "best", successes, 3, 0, json.dumps(_outcomes(successes))),
            )
    db.close()


def _table_info(db: sqlite3.Connection, table: str) -> list[tuple[str, str, int, int]]:
    """(name, type, not null, position in the primary key) of each column of ``table``."""
    return [(name, kind, notnull, pk) for _, name, kind, notnull, _, pk in db.execute(f"PRAGMA table_info({table})")]


def _tables(db: sqlite3.Connection) -> set[str]:
    return {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}


ADDED_TYPES = {"lost_in": "TEXT", "seconds_judge": "REAL"}
"""The SQL types of the columns added since version 3."""


def test_a_fresh_database_has_version_3s_tables_but_for_the_renamed_added_and_stricter_columns(tmp_path):
    ResultStore(tmp_path / "fresh.sqlite").close()
    old = sqlite3.connect(":memory:")
    old.executescript(V3_SCHEMA)
    fresh = sqlite3.connect(tmp_path / "fresh.sqlite")
    assert _tables(fresh) == _tables(old) == {t.table for t in TABLES}
    for table in sorted(_tables(old)):
        renamed, stricter = RENAMED.get(table, {}), NOT_NULL_NOW.get(table, set())
        expected = [
            (renamed.get(name, name), kind, int(notnull or name in stricter), pk)
            for name, kind, notnull, pk in _table_info(old, table)
        ] + [(name, ADDED_TYPES[name], 0, 0) for added in ADDED.values() for name in added.get(table, ())]
        assert sorted(_table_info(fresh, table)) == sorted(expected), table  # in the rows' field order
    assert _table_info(fresh, "objects")[2] == ("class", "TEXT", 1, 0)  # ObjectRow.object_class, named by its field
    assert _table_info(fresh, "transfer")[4:8] == [
        ("mujoco_success", "INTEGER", 1, 0),
        ("successes", "INTEGER", 1, 0),
        ("samples", "INTEGER", 1, 0),
        ("holds", "INTEGER", 1, 0),
    ]
    fresh.close()
    old.close()


V3_REFINEMENT_COLUMNS = (
    "object",
    "refiner",
    "start_x",
    "start_y",
    "start_theta",
    "start_w",
    "best_x",
    "best_y",
    "best_theta",
    "best_w",
)


def test_a_version_3_database_is_accepted_and_upgraded_in_place_with_the_same_values(tmp_path):
    path = tmp_path / "results.sqlite"
    _v3_database(path)
    before = path.read_bytes()
    assert check_results_file(path) and path.read_bytes() == before  # upgradable; the check only reads
    store = ResultStore(path)
    assert store.meta("schema_version") == str(SCHEMA_VERSION) == "6"
    assert store.meta("created") == "2024-01-01T00:00:00+00:00"
    assert store.read(RefinementRow) == [
        RefinementRow(
            **dict(
                zip(V3_REFINEMENT_COLUMNS, ("a", "cem", 300.0, 200.0, 0.0, 40.0, 302.0, 201.0, 5.0, 42.0), strict=True)
            ),
            **dict(
                zip(
                    ("start_score", "best_score", "solved", "verified_success", "verified_score"),
                    (-1.0, 0.9, True, True, 0.85),
                    strict=True,
                )
            ),
            trials_used=30,
            trials_to_first_success=12,
            evaluations=10,
            cache_hits=2,
            wall_s=1.5,
            episode_rewards=(0.1, 0.2),
            episode_series={"episode_td_losses": [None, 0.5], "episode_epsilons": [1.0, 0.9]},
            objective="robust",
            centre_trials_used=20,
            verify_samples=50,
            verify_successes=47,
            verify_p=0.94,
            verify_ci_low=0.84,
            verify_ci_high=0.98,
        )
    ]
    assert store.read(RobustnessRow) == [
        RobustnessRow("a", "refined:cem", 302.0, 201.0, 5.0, 42.0, 20, 17, 0.85, 0.64, 0.95, 7)
    ]
    assert store.read(TransferRow) == [
        TransferRow("a", "cem", "refined", "pybullet", True, 2, 3, False, _outcomes(2)),
        TransferRow("a", "cem", "start", "pybullet", False, 0, 3, False, _outcomes(0)),
    ]
    assert [(o.name, o.object_class) for o in store.read(ObjectRow)] == [("a", ObjectClass.UNGRASPABLE_GEOMETRY)]
    store.put([RobustnessRow("a", "start", 300.0, 200.0, 0.0, 40.0, 20, 1, 0.05, 0.01, 0.24, 7)])
    assert [r.grasp for r in store.read(RobustnessRow)] == ["refined:cem", "start"]  # the upgraded table takes rows
    store.close()
    upgraded = sqlite3.connect(path)
    assert [c[0] for c in _table_info(upgraded, "robustness")][8:11] == ["p", "ci_low", "ci_high"]
    assert [c[0] for c in _table_info(upgraded, "refinements")][-2:] == ["verify_ci_low", "verify_ci_high"]
    upgraded.close()
    assert check_results_file(path)
    ResultStore(path).close()  # a version-4 database opens as it is


def test_the_upgrade_is_one_transaction(tmp_path):
    path = tmp_path / "results.sqlite"
    _v3_database(path)
    with sqlite3.connect(path) as db:  # the upgrade's last step, the new version, fails
        db.execute("CREATE TRIGGER refuse BEFORE UPDATE ON meta BEGIN SELECT RAISE(ABORT, 'refused'); END")
    db.close()
    with pytest.raises(sqlite3.IntegrityError, match="refused"):
        ResultStore(path)
    db = sqlite3.connect(path)
    assert db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() == ("3",)
    assert "probability" in {c[0] for c in _table_info(db, "robustness")}
    assert db.execute("SELECT grasp FROM transfer ORDER BY grasp").fetchall() == [("best",), ("start",)]
    db.close()


def test_a_version_3_database_that_cannot_be_written_is_one_error_naming_it(tmp_path, monkeypatch):
    path = tmp_path / "results.sqlite"
    _v3_database(path)
    before = path.read_bytes()
    connect = sqlite3.connect

    def read_only(database, *args, **kwargs):  # as a file without write access opens (the tests may run as root)
        if kwargs.get("uri"):
            return connect(database, *args, **kwargs)
        return connect(f"{Path(database).resolve().as_uri()}?mode=ro", *args, uri=True, **kwargs)

    monkeypatch.setattr("grasprefine.store.sqlite3.connect", read_only)
    with pytest.raises(ResultsFileError) as raised:
        ResultStore(path)
    assert str(raised.value).startswith(
        f"{path}: results schema version 3 needs upgrading to 6 in place, which needs write access to the file "
        "(SQLite: attempt to write a readonly database)"
    )
    assert "\n" not in str(raised.value) and path.read_bytes() == before


@dataclasses.dataclass(frozen=True)
class _Reordered(Row):
    """A row of a table whose columns stand in another order than the row's fields."""

    table: ClassVar[str] = "shuffled"
    primary_key: ClassVar[tuple[str, ...]] = ("name",)
    name: str
    flag: bool
    numbers: tuple[float, ...]
    note: str | None


def test_rows_are_stored_and_read_by_column_name(tmp_path):
    store = ResultStore(tmp_path / "results.sqlite")
    store.db.execute("CREATE TABLE shuffled (note TEXT, numbers TEXT, flag INTEGER, name TEXT PRIMARY KEY)")
    rows = [_Reordered("b", True, (1.5, 2.0), None), _Reordered("a", False, (), "n")]
    store.put(rows)
    assert store.read(_Reordered) == rows[::-1]
    assert store.db.execute("SELECT note, numbers, flag, name FROM shuffled ORDER BY name").fetchall() == [
        ("n", "[]", 0, "a"),
        (None, "[1.5, 2.0]", 1, "b"),
    ]
    store.close()


def test_a_field_without_an_sql_type_is_refused():
    @dataclasses.dataclass(frozen=True)
    class Tagged(Row):
        table: ClassVar[str] = "tagged"
        primary_key: ClassVar[tuple[str, ...]] = ("name",)
        name: str
        tags: set[str]

    with pytest.raises(TypeError, match="field tags: no SQL type for its type hint set"):
        columns(Tagged)


def _result(robust: bool) -> SimpleNamespace:
    """A stand-in of a RefinementResult with the attributes RefinementRow.of reads."""
    verification = {
        "verify_samples": 50,
        "verify_successes": 47,
        "verify_p": 0.94,
        "verify_ci_low": 0.84,
        "verify_ci_high": 0.98,
    }
    return SimpleNamespace(
        object="a",
        refiner="dqn",
        start=GraspRect(300.0, 200.0, 0.0, 40.0),
        best=GraspRect(302.0, 201.0, 5.0, 42.0),
        start_result=SimpleNamespace(score=-1.0),
        best_result=SimpleNamespace(score=0.9),
        solved=True,
        verified_success=robust,
        verification=SimpleNamespace(score=0.85, trials=()),
        trials_used=30,
        trials_to_first_success=12,
        evaluations=10,
        cache_hits=2,
        wall_s=1.5,
        episode_rewards=(0.1, 0.2),
        episode_td_losses=(None, 0.5),
        episode_epsilons=(1.0, 0.9),
        objective="robust" if robust else "paper",
        centre_trials_used=20 if robust else 0,
        verification_record=verification if robust else {},
    )


def test_a_refinement_results_row_holds_what_the_result_says():
    paper = RefinementRow.of(_result(robust=False))
    assert paper == RefinementRow(
        **dict(zip(V3_REFINEMENT_COLUMNS, ("a", "dqn", 300.0, 200.0, 0.0, 40.0, 302.0, 201.0, 5.0, 42.0), strict=True)),
        start_score=-1.0,
        best_score=0.9,
        solved=True,
        verified_success=False,
        verified_score=0.85,
        trials_used=30,
        trials_to_first_success=12,
        evaluations=10,
        cache_hits=2,
        wall_s=1.5,
        episode_rewards=(0.1, 0.2),
        episode_series={"episode_td_losses": [None, 0.5], "episode_epsilons": [1.0, 0.9]},
        objective="paper",
        centre_trials_used=0,
    )
    robust = RefinementRow.of(_result(robust=True))
    assert robust == dataclasses.replace(
        paper,
        verified_success=True,
        objective="robust",
        centre_trials_used=20,
        verify_samples=50,
        verify_successes=47,
        verify_p=0.94,
        verify_ci_low=0.84,
        verify_ci_high=0.98,
    )
    assert (robust.start, robust.best) == (GraspRect(300.0, 200.0, 0.0, 40.0), GraspRect(302.0, 201.0, 5.0, 42.0))


def test_a_refinement_is_stored_as_before(tmp_path):
    """The values of a row go to the columns as version 3 stored them (JSON text, 0/1, the class's value)."""
    store = ResultStore(tmp_path / "results.sqlite")
    row = RefinementRow.of(_result(robust=True))
    store.add(ObjectRecord("a", 0, ObjectClass.UNGRASPABLE_GEOMETRY, refinements=[row]))
    assert store.read(RefinementRow) == [row]
    stored = store.content()
    assert stored["objects"][0]["class"] == "ungraspable_geometry"
    refinement = stored["refinements"][0]
    assert refinement["episode_series"] == '{"episode_td_losses": [null, 0.5], "episode_epsilons": [1.0, 0.9]}'
    assert [refinement[k] for k in ("episode_rewards", "solved", "verify_ci_high")] == ["[0.1, 0.2]", 1, 0.98]
    assert "wall_s" not in refinement and store.content(include_timings=True)["refinements"][0]["wall_s"] == 1.5
    store.close()


def test_a_version_4_database_gains_the_phase_column_and_keeps_its_trials(tmp_path):
    path = tmp_path / "results.sqlite"
    store = ResultStore(path)
    trial = TrialRow("a", 0, 0, False, "dropped", 12.0, -0.9, 0.03, None, "shake")
    store.db.execute(TrialRow.insert_sql(), trial.to_sql())
    store.db.commit()
    store.close()
    with sqlite3.connect(path) as db:  # as version 4 made it: trials without lost_in, objects without seconds_judge
        for table in ("trials", "verification_trials"):
            db.execute(f"ALTER TABLE {table} DROP COLUMN lost_in")
        db.execute("ALTER TABLE objects DROP COLUMN seconds_judge")
        db.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    db.close()
    assert check_results_file(path)
    upgraded = ResultStore(path)
    assert upgraded.meta("schema_version") == "6"
    assert upgraded.read(TrialRow) == [dataclasses.replace(trial, lost_in=None)]  # not recorded before version 5
    columns = [row[1] for row in upgraded.db.execute("PRAGMA table_info(verification_trials)")]
    assert columns[-1] == "lost_in"
    assert [row[1] for row in upgraded.db.execute("PRAGMA table_info(objects)")][-1] == "seconds_judge"
    upgraded.close()


def test_a_version_5_database_gains_the_judging_time_and_keeps_its_objects(tmp_path):
    path = tmp_path / "results.sqlite"
    store = ResultStore(path)
    store.add(ObjectRecord("a", 0, ObjectClass.GRASPABLE, seconds={"setup": 1.0, "trials": 2.0, "judge": 30.0}))
    (stored,) = store.read(ObjectRow)
    assert (stored.seconds_trials, stored.seconds_judge) == (2.0, 30.0)
    store.close()
    with sqlite3.connect(path) as db:  # as version 5 made it: objects without seconds_judge
        db.execute("ALTER TABLE objects DROP COLUMN seconds_judge")
        db.execute("UPDATE meta SET value = '5' WHERE key = 'schema_version'")
    db.close()
    upgraded = ResultStore(path)
    assert upgraded.meta("schema_version") == "6"
    assert upgraded.read(ObjectRow) == [dataclasses.replace(stored, seconds_judge=None)]  # not recorded before 6
    upgraded.close()
