"""The results database of a run: one SQLite file, written one object per transaction.

Schema (version 1; ``meta.schema_version``):

* ``meta(key, value)``: ``schema_version``, ``config`` (the run's configuration as JSON), ``created``.
* ``objects(name PK, position, class, reason, min_width_m, candidates, seconds_setup, seconds_label,
  seconds_trials, seconds_refine, image_png, finished_at)``: one row per finished object, its class
  (``graspable`` …), the error or exclusion reason, stage timings (s) and the overhead image (PNG bytes).
* ``candidates(object, idx, x, y, theta, w, features, success, score)``: the labeller's candidates.
* ``trials(object, candidate, trial, success, outcome, rotation_deg, score, lift_m, sim_error)``: every trial
  of every candidate.
* ``refinements(object, refiner, start_*, best_*, start_score, best_score, solved, verified_success,
  verified_score, trials_used, trials_to_first_success, evaluations, cache_hits, wall_s, episode_rewards)``.
* ``verification_trials(object, refiner, trial, success, outcome, rotation_deg, score)``: the fresh trials.
* ``robustness(object, grasp, x, y, theta, w, samples, successes, probability, low, high, seed)``: written by
  ``grasprefine robustness``; ``grasp`` is ``geometric`` (the best candidate) or ``refined:REFINER``.
* ``transfer(object, refiner, grasp, engine, mujoco_success, successes, trials, success, outcomes)``: written by
  ``grasprefine transfer``; ``grasp`` is ``start`` or ``best``.

An object's rows are committed together, so a run killed at any moment holds whole objects only; a resumed
run skips the objects already present.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS objects (
    name TEXT PRIMARY KEY, position INTEGER NOT NULL, class TEXT NOT NULL, reason TEXT NOT NULL,
    min_width_m REAL, candidates INTEGER NOT NULL, seconds_setup REAL, seconds_label REAL,
    seconds_trials REAL, seconds_refine REAL, image_png BLOB, finished_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS candidates (
    object TEXT NOT NULL REFERENCES objects(name), idx INTEGER NOT NULL, x REAL, y REAL, theta REAL, w REAL,
    features TEXT NOT NULL, success INTEGER NOT NULL, score REAL NOT NULL, PRIMARY KEY (object, idx)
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
    cache_hits INTEGER, wall_s REAL, episode_rewards TEXT NOT NULL, PRIMARY KEY (object, refiner)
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
CREATE TABLE IF NOT EXISTS verification_trials (
    object TEXT NOT NULL, refiner TEXT NOT NULL, trial INTEGER NOT NULL, success INTEGER NOT NULL,
    outcome TEXT NOT NULL, rotation_deg REAL NOT NULL, score REAL NOT NULL, PRIMARY KEY (object, refiner, trial)
);
"""

TIMING_COLUMNS = {"seconds_setup", "seconds_label", "seconds_trials", "seconds_refine", "finished_at", "wall_s"}
"""Columns that measure time and differ between otherwise identical runs."""


@dataclass
class ObjectRecord:
    """Everything a run stores about one object (built by the pipeline's per-object task).

    Attributes:
        name: object specification.
        position: index of the object in the run's object list.
        object_class: the candidate-evaluation class.
        reason: error, exclusion or no-candidate reason.
        min_width_m: narrowest top-view width, metres (None on error).
        seconds: stage timings, seconds.
        image_png: the overhead RGB image as PNG bytes (None on error).
        candidates: rows of ``(idx, x, y, theta, w, features_json, success, score)``.
        trials: rows of ``(candidate, trial, success, outcome, rotation_deg, score, lift_m, sim_error)``.
        refinements: one dictionary per refiner (see :meth:`RefinementResult.to_dict`).
        verification_trials: rows of ``(refiner, trial, success, outcome, rotation_deg, score)``.
    """

    name: str
    position: int
    object_class: str
    reason: str = ""
    min_width_m: float | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    image_png: bytes | None = None
    candidates: list[tuple] = field(default_factory=list)
    trials: list[tuple] = field(default_factory=list)
    refinements: list[dict[str, Any]] = field(default_factory=list)
    verification_trials: list[tuple] = field(default_factory=list)


class ResultStore:
    """The SQLite results database of one run (created if missing)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.db = sqlite3.connect(path)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(_SCHEMA)
        version = self.meta("schema_version")
        if version is None:
            self.set_meta("schema_version", str(SCHEMA_VERSION))
            self.set_meta("created", datetime.now(UTC).isoformat(timespec="seconds"))
        elif int(version) != SCHEMA_VERSION:
            raise ValueError(f"{path}: results schema version {version}, this grasprefine reads {SCHEMA_VERSION}")

    def close(self) -> None:
        """Close the database."""
        self.db.close()

    def meta(self, key: str) -> str | None:
        """A value of the ``meta`` table."""
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def set_meta(self, key: str, value: str) -> None:
        """Set a value of the ``meta`` table."""
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    def finished(self) -> set[str]:
        """Names of the objects already stored."""
        return {row[0] for row in self.db.execute("SELECT name FROM objects")}

    def add(self, record: ObjectRecord) -> None:
        """Store one object and all its rows in one transaction (a no-op if it is already stored)."""
        if record.name in self.finished():
            return
        s = record.seconds
        with self.db:
            self.db.execute(
                "INSERT INTO objects VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    record.name,
                    record.position,
                    record.object_class,
                    record.reason,
                    record.min_width_m,
                    len(record.candidates),
                    s.get("setup"),
                    s.get("label"),
                    s.get("trials"),
                    s.get("refine"),
                    record.image_png,
                    datetime.now(UTC).isoformat(timespec="seconds"),
                ),
            )
            self.db.executemany(
                "INSERT INTO candidates VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(record.name, *row) for row in record.candidates],
            )
            self.db.executemany(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", [(record.name, *row) for row in record.trials]
            )
            for r in record.refinements:
                self.db.execute(
                    "INSERT INTO refinements VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        record.name,
                        r["refiner"],
                        *r["start"],
                        *r["best"],
                        r["start_score"],
                        r["best_score"],
                        int(r["solved"]),
                        int(r["verified_success"]),
                        r["verified_score"],
                        r["trials_used"],
                        r["trials_to_first_success"],
                        r["evaluations"],
                        r["cache_hits"],
                        r["wall_s"],
                        json.dumps(r["episode_rewards"]),
                    ),
                )
            self.db.executemany(
                "INSERT INTO verification_trials VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(record.name, *row) for row in record.verification_trials],
            )

    def rows(self, table: str) -> list[dict[str, Any]]:
        """Every row of ``table`` as dictionaries, in primary-key order."""
        order = {
            "objects": "position",
            "candidates": "object, idx",
            "trials": "object, candidate, trial",
            "refinements": "object, refiner",
            "verification_trials": "object, refiner, trial",
            "robustness": "object, grasp",
            "transfer": "object, refiner, grasp, engine",
            "meta": "key",
        }
        cursor = self.db.execute(f"SELECT * FROM {table} ORDER BY {order[table]}")
        names = [d[0] for d in cursor.description]
        return [dict(zip(names, row, strict=True)) for row in cursor]

    def content(self, include_timings: bool = False) -> dict[str, list[dict[str, Any]]]:
        """All result tables (timings dropped unless asked): what two runs with the same seed must share."""
        content = {}
        for table in ("objects", "candidates", "trials", "refinements", "verification_trials"):
            rows = self.rows(table)
            if not include_timings:
                rows = [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]
            content[table] = rows
        return content
