"""Memoised grasp evaluations: exactly what a fresh simulation returns, in memory and optionally on disk.

A key is (object, rectangle, trials, seed, first trial, simulator-settings digest). The disk cache is one
SQLite file shared by any number of objects and runs; a cached answer is the complete grasp result.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import asdict
from pathlib import Path

from grasprefine.types import GraspRect, GraspResult, Outcome, TrialResult, WorldGrasp


def cache_key(obj: str, rect: GraspRect, trials: int, seed: int, first_trial: int, digest: str) -> str:
    """The cache key of one grasp evaluation (the rectangle at full float precision)."""
    return json.dumps([obj, [repr(v) for v in rect.as_tuple()], trials, seed, first_trial, digest])


def result_to_record(result: GraspResult) -> str:
    """A complete JSON record of a grasp result."""
    return json.dumps(asdict(result))


def result_from_record(record: str) -> GraspResult:
    """The grasp result of :func:`result_to_record`, equal to the original."""
    data = json.loads(record)
    trials = tuple(
        TrialResult(**{**t, "outcome": Outcome(t["outcome"]), "perturbation": t["perturbation"]})
        for t in data["trials"]
    )
    world = data["world"]
    world = WorldGrasp(**{**world, "position": tuple(world["position"])})
    return GraspResult(GraspRect(**data["rect"]), world, trials)


class ResultCache:
    """Grasp results by key, in memory, backed by an SQLite file when ``path`` is given.

    Counts ``hits`` and ``misses`` of :meth:`get`.
    """

    def __init__(self, path: Path | None = None) -> None:
        self._memory: dict[str, GraspResult] = {}
        self.hits = 0
        self.misses = 0
        self._db: sqlite3.Connection | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(path, check_same_thread=False)
            self._db.execute("CREATE TABLE IF NOT EXISTS grasp_results (key TEXT PRIMARY KEY, record TEXT NOT NULL)")
            self._db.commit()

    def get(self, key: str) -> GraspResult | None:
        """The cached result, or None (a miss)."""
        result = self._memory.get(key)
        if result is None and self._db is not None:
            row = self._db.execute("SELECT record FROM grasp_results WHERE key = ?", (key,)).fetchone()
            if row is not None:
                result = self._memory[key] = result_from_record(row[0])
        if result is None:
            self.misses += 1
        else:
            self.hits += 1
        return result

    def peek(self, key: str) -> GraspResult:
        """A result known to be in memory, without counting a hit or a miss."""
        return self._memory[key]

    def put(self, key: str, result: GraspResult) -> None:
        """Store a freshly simulated result."""
        self._memory[key] = result
        if self._db is not None:
            self._db.execute(
                "INSERT OR REPLACE INTO grasp_results (key, record) VALUES (?, ?)", (key, result_to_record(result))
            )
            self._db.commit()

    def close(self) -> None:
        """Close the disk file, if any."""
        if self._db is not None:
            self._db.close()
            self._db = None
