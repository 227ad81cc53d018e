"""The results database of a run: one SQLite file, written one object per transaction, read as typed rows.

Schema (version 3; ``meta.schema_version``):

* ``meta(key, value)``: ``schema_version``, ``config`` (the run's configuration as JSON), ``created``,
  ``versions`` (grasprefine's and the result-moving libraries' versions when the run started, JSON;
  :mod:`grasprefine.versions`).
* ``objects(name PK, position, class, reason, min_width_m, candidates, seconds_setup, seconds_label,
  seconds_trials, seconds_refine, image_png, finished_at)``: one row per finished object, its
  :class:`~grasprefine.evaluation.ObjectClass`, the error or exclusion reason, stage timings (s) and the
  overhead image (PNG bytes).
* ``candidates(object, idx, x, y, theta, w, features, success, score, robust_samples, robust_successes,
  robust_p, robust_mean_score)``: the labeller's candidates, their N-trial result and, under the ``robust``
  objective, their sequential robust estimate (NULL under ``paper``).
* ``trials(object, candidate, trial, success, outcome, rotation_deg, score, lift_m, sim_error)``: every trial
  of every candidate.
* ``refinements(object, refiner, start_*, best_*, start_score, best_score, solved, verified_success,
  verified_score, trials_used, trials_to_first_success, evaluations, cache_hits, wall_s, episode_rewards,
  episode_series, objective, centre_trials_used, verify_samples, verify_successes, verify_p, verify_low,
  verify_high)``: ``episode_series`` holds every other per-episode series the refiner's result exposes; the
  ``verify_*`` columns hold the robust verification (fresh samples, successes, p, Wilson interval; NULL under
  ``paper``).
* ``refinement_errors(object, refiner, error)``: a refiner that raised on an object (the object's other
  refiners are kept).
* ``verification_trials(object, refiner, trial, success, outcome, rotation_deg, score)``: the fresh trials
  (under ``robust`` the fresh uncertainty samples).
* ``robustness(object, grasp, x, y, theta, w, samples, successes, probability, low, high, seed)``: written by
  ``grasprefine robustness``; ``grasp`` is ``start`` (the refiners' failed start), ``geometric`` (the best
  candidate) or ``refined:REFINER``.
* ``transfer(object, refiner, grasp, engine, mujoco_success, successes, trials, success, outcomes)``: written by
  ``grasprefine transfer``; ``grasp`` is ``start`` or ``best``.
* ``views(object, camera, arrays_npz, settings_digest, matches_run_image)``: written by the fidelity commands;
  the overhead view that maps an object's grasps to the world (:mod:`grasprefine.fidelity.views`).

An object's rows are committed together, so a run killed at any moment holds whole objects only; a resumed
run skips the objects already present.
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import typing
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from grasprefine.evaluation import ObjectClass
from grasprefine.types import GraspRect

SCHEMA_VERSION = 3

_SCHEMA = """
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

TIMING_COLUMNS = {"seconds_setup", "seconds_label", "seconds_trials", "seconds_refine", "finished_at", "wall_s"}
"""Columns that measure time and differ between otherwise identical runs."""

RECT_FIELDS = ("x", "y", "theta", "w")
"""The columns of a grasp rectangle, after an optional prefix (``start_``, ``best_``)."""


def rect_columns(rect: GraspRect, prefix: str = "") -> dict[str, float]:
    """The columns ``{prefix}x … {prefix}w`` of ``rect`` (pixels, degrees)."""
    return {f"{prefix}{k}": v for k, v in zip(RECT_FIELDS, rect.as_tuple(), strict=True)}


def _rect(row: Any, prefix: str = "") -> GraspRect:
    return GraspRect(*(getattr(row, f"{prefix}{k}") for k in RECT_FIELDS))


class Row:
    """A typed row of one table: the dataclass fields are the columns, in order.

    Booleans are stored as 0/1, :class:`ObjectClass` as its value, tuples and dictionaries as JSON.
    """

    table: ClassVar[str]
    order: ClassVar[str]

    def to_sql(self) -> tuple[Any, ...]:
        """The column values as SQLite stores them."""
        values = []
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, bool):
                value = int(value)
            elif isinstance(value, ObjectClass):
                value = str(value)
            elif isinstance(value, tuple | dict):
                value = json.dumps(list(value) if isinstance(value, tuple) else value)
            values.append(value)
        return tuple(values)

    @classmethod
    def from_sql(cls, values: tuple[Any, ...]) -> Any:
        """The row from SQLite column values (see :meth:`to_sql`)."""
        hints = typing.get_type_hints(cls)
        kwargs = {}
        for f, value in zip(dataclasses.fields(cls), values, strict=True):  # type: ignore[arg-type]
            hint = hints[f.name]
            origin = typing.get_origin(hint)
            if hint is bool:
                value = bool(value)
            elif hint is ObjectClass:
                value = ObjectClass(value)
            elif origin is tuple:
                value = tuple(json.loads(value))
            elif origin is dict:
                value = json.loads(value)
            kwargs[f.name] = value
        return cls(**kwargs)


@dataclass(frozen=True)
class ObjectRow(Row):
    """One finished object (``objects``); seconds are wall time of each stage, ``image_png`` PNG bytes."""

    table: ClassVar[str] = "objects"
    order: ClassVar[str] = "position"
    name: str
    position: int
    object_class: ObjectClass
    reason: str
    min_width_m: float | None
    candidates: int
    seconds_setup: float | None
    seconds_label: float | None
    seconds_trials: float | None
    seconds_refine: float | None
    image_png: bytes | None
    finished_at: str


@dataclass(frozen=True)
class CandidateRow(Row):
    """A labeller candidate (pixels, degrees) with its result over the run's N trials and, under the ``robust``
    objective, its robust estimate (``robust_*``, None under ``paper``) (``candidates``)."""

    table: ClassVar[str] = "candidates"
    order: ClassVar[str] = "object, idx"
    object: str
    idx: int
    x: float
    y: float
    theta: float
    w: float
    features: dict[str, Any]
    success: bool
    score: float
    robust_samples: int | None
    robust_successes: int | None
    robust_p: float | None
    robust_mean_score: float | None

    @property
    def rect(self) -> GraspRect:
        """The candidate's rectangle."""
        return _rect(self)


@dataclass(frozen=True)
class TrialRow(Row):
    """One trial of one candidate (``trials``): rotation in degrees, lift in metres."""

    table: ClassVar[str] = "trials"
    order: ClassVar[str] = "object, candidate, trial"
    object: str
    candidate: int
    trial: int
    success: bool
    outcome: str
    rotation_deg: float
    score: float
    lift_m: float
    sim_error: str | None


@dataclass(frozen=True)
class RefinementRow(Row):
    """One refiner on one object (``refinements``).

    ``solved``: the search met the stop rule; ``verified_success``: the best grasp succeeded in N fresh trials;
    ``trials_to_first_success``: simulated trials until the search first found a grasp succeeding in all N
    trials (``robust``: a robust success, on its confirmation samples when confirmed; None: never); ``wall_s``
    in seconds; ``episode_rewards`` the average reward of each episode; ``episode_series`` any other
    per-episode series of the refiner, by name; ``objective`` the objective of the search;
    ``centre_trials_used`` the samples of the centre phase (``robust``); ``verify_*`` the robust verification:
    fresh samples, successes, p and its Wilson interval (None under ``paper``).
    """

    table: ClassVar[str] = "refinements"
    order: ClassVar[str] = "object, refiner"
    object: str
    refiner: str
    start_x: float
    start_y: float
    start_theta: float
    start_w: float
    best_x: float
    best_y: float
    best_theta: float
    best_w: float
    start_score: float
    best_score: float
    solved: bool
    verified_success: bool
    verified_score: float | None
    trials_used: int
    trials_to_first_success: int | None
    evaluations: int
    cache_hits: int
    wall_s: float
    episode_rewards: tuple[float, ...]
    episode_series: dict[str, list[float]]
    objective: str
    centre_trials_used: int
    verify_samples: int | None
    verify_successes: int | None
    verify_p: float | None
    verify_low: float | None
    verify_high: float | None

    @property
    def start(self) -> GraspRect:
        """The failed candidate the refinement started from."""
        return _rect(self, "start_")

    @property
    def best(self) -> GraspRect:
        """The best grasp the refinement found."""
        return _rect(self, "best_")

    @staticmethod
    def from_result(name: str, result: dict[str, Any]) -> RefinementRow:
        """The row of a refinement result's dictionary (:meth:`RefinementResult.to_dict`) on object ``name``."""
        series = {
            k: list(v)
            for k, v in result.items()
            if k.startswith("episode_") and k != "episode_rewards" and isinstance(v, list | tuple)
        }
        robust = result["robust_verification"] or {}
        low, high = robust.get("ci", (None, None))
        return RefinementRow(
            object=name,
            refiner=result["refiner"],
            **rect_columns(GraspRect(*result["start"]), "start_"),
            **rect_columns(GraspRect(*result["best"]), "best_"),
            start_score=result["start_score"],
            best_score=result["best_score"],
            solved=bool(result["solved"]),
            verified_success=bool(result["verified_success"]),
            verified_score=result["verified_score"],
            trials_used=result["trials_used"],
            trials_to_first_success=result["trials_to_first_success"],
            evaluations=result["evaluations"],
            cache_hits=result["cache_hits"],
            wall_s=result["wall_s"],
            episode_rewards=tuple(result["episode_rewards"]),
            episode_series=series,
            objective=result["objective"],
            centre_trials_used=result["centre_trials_used"],
            verify_samples=robust.get("samples"),
            verify_successes=robust.get("successes"),
            verify_p=robust.get("p"),
            verify_low=low,
            verify_high=high,
        )


@dataclass(frozen=True)
class RefinementErrorRow(Row):
    """A refiner that raised on an object (``refinement_errors``): the exception's type and message."""

    table: ClassVar[str] = "refinement_errors"
    order: ClassVar[str] = "object, refiner"
    object: str
    refiner: str
    error: str


@dataclass(frozen=True)
class VerificationTrialRow(Row):
    """One fresh trial of a refinement's best grasp (``verification_trials``); rotation in degrees."""

    table: ClassVar[str] = "verification_trials"
    order: ClassVar[str] = "object, refiner, trial"
    object: str
    refiner: str
    trial: int
    success: bool
    outcome: str
    rotation_deg: float
    score: float


@dataclass(frozen=True)
class RobustnessRow(Row):
    """A grasp's success under robustness perturbations (``robustness``): ``low``/``high`` the 95 % Wilson
    interval of ``probability`` = successes / samples."""

    table: ClassVar[str] = "robustness"
    order: ClassVar[str] = "object, grasp"
    object: str
    grasp: str
    x: float
    y: float
    theta: float
    w: float
    samples: int
    successes: int
    probability: float
    low: float
    high: float
    seed: int

    @property
    def rect(self) -> GraspRect:
        """The grasp checked."""
        return _rect(self)


@dataclass(frozen=True)
class TransferRow(Row):
    """A start or best grasp re-run in another model (``transfer``): ``success`` means all ``trials`` succeeded."""

    table: ClassVar[str] = "transfer"
    order: ClassVar[str] = "object, refiner, grasp, engine"
    object: str
    refiner: str
    grasp: str
    engine: str
    mujoco_success: bool
    successes: int
    trials: int
    success: bool
    outcomes: tuple[str, ...]


@dataclass(frozen=True)
class ViewRow(Row):
    """The overhead view of one object as the run's simulator sees it (``views``): what maps its image
    rectangles to world grasps without a physics scene.

    ``camera`` holds the :class:`~grasprefine.types.CameraModel`'s fields; ``arrays_npz`` a compressed ``.npz``
    of ``depth`` (H × W float32, metres) and ``mask`` (H × W bool); ``settings_digest`` the digest of the
    simulator settings it was rendered with; ``matches_run_image`` whether its RGB image equals the one the run
    stored for the object.
    """

    table: ClassVar[str] = "views"
    order: ClassVar[str] = "object"
    object: str
    camera: dict[str, Any]
    arrays_npz: bytes
    settings_digest: str
    matches_run_image: bool


R = TypeVar("R", bound=Row)

RESULT_TABLES: tuple[type[Row], ...] = (
    ObjectRow,
    CandidateRow,
    TrialRow,
    RefinementRow,
    RefinementErrorRow,
    VerificationTrialRow,
)
"""The tables a run writes (robustness and transfer are added by later commands)."""


@dataclass
class ObjectRecord:
    """Everything a run stores about one object (built by the pipeline's per-object task).

    Attributes:
        name: object specification.
        position: index of the object in the run's object list.
        object_class: the candidate-evaluation class.
        reason: error, exclusion or no-candidate reason.
        min_width_m: narrowest top-view width, metres (None on error).
        seconds: stage timings (``setup``, ``label``, ``trials``, ``refine``), seconds.
        image_png: the overhead RGB image as PNG bytes (None on error).
        candidates, trials, refinements, refinement_errors, verification_trials: the object's rows.
    """

    name: str
    position: int
    object_class: ObjectClass
    reason: str = ""
    min_width_m: float | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    image_png: bytes | None = None
    candidates: list[CandidateRow] = field(default_factory=list)
    trials: list[TrialRow] = field(default_factory=list)
    refinements: list[RefinementRow] = field(default_factory=list)
    refinement_errors: list[RefinementErrorRow] = field(default_factory=list)
    verification_trials: list[VerificationTrialRow] = field(default_factory=list)

    def row(self) -> ObjectRow:
        """The object's own row (``finished_at`` now)."""
        s = self.seconds
        return ObjectRow(
            self.name,
            self.position,
            self.object_class,
            self.reason,
            self.min_width_m,
            len(self.candidates),
            s.get("setup"),
            s.get("label"),
            s.get("trials"),
            s.get("refine"),
            self.image_png,
            datetime.now(UTC).isoformat(timespec="seconds"),
        )


class ResultsFileError(ValueError):
    """A results database that cannot be used: not an SQLite database, damaged, not grasprefine's, or of another
    schema version. The message starts with the file's path."""


def check_results_file(path: Path) -> bool:
    """Check an existing results database, reading it only; True if it holds grasprefine's tables, False if it is
    an empty database (a 0-byte file included), which a new run may fill.

    A write-ahead log beside the file (``results.sqlite-wal``, left by a run that was killed) is read as part of
    the database and left as it is; without one the file is opened immutable, so the check creates no file.

    Raises:
        ResultsFileError: the file is not a database, fails SQLite's ``quick_check`` (truncated or otherwise
            damaged), holds other tables than grasprefine's, or is of another schema version.
    """
    logged = path.with_name(path.name + "-wal").exists()
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro{'' if logged else '&immutable=1'}", uri=True)
    except sqlite3.Error as error:
        raise ResultsFileError(f"{path}: cannot open it as a database ({error})") from None
    try:
        problems = [row[0] for row in db.execute("PRAGMA quick_check")]
        if problems != ["ok"]:
            raise ResultsFileError(f"{path}: damaged database (SQLite's quick_check: {problems[0]})")
        tables = sorted(row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'"))
        if not tables:
            return False
        version = None
        if "meta" in tables:
            version = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    except sqlite3.DatabaseError as error:
        raise ResultsFileError(f"{path}: damaged, or not an SQLite database (SQLite: {error})") from None
    finally:
        db.close()
    if version is None:
        raise ResultsFileError(f"{path}: not a grasprefine results database (its tables: {', '.join(tables)})")
    if version[0] != str(SCHEMA_VERSION):
        raise ResultsFileError(f"{path}: results schema version {version[0]}, this grasprefine reads {SCHEMA_VERSION}")
    return True


class ResultStore:
    """The SQLite results database of one run (created if missing; an existing one is checked first by
    :func:`check_results_file`, and nothing is written to a file that fails the check).

    A new database gets its tables and its ``schema_version`` in one transaction, so a run killed while creating
    it leaves an empty database or a whole one.
    """

    def __init__(self, path: Path, checked: bool = False) -> None:
        """Open (or create) the database at ``path``; ``checked``: :func:`check_results_file` has just found
        grasprefine's tables in it, and is not repeated."""
        fresh = not checked and (not path.exists() or not check_results_file(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.db = sqlite3.connect(path)
        self.db.execute("PRAGMA journal_mode=WAL")
        if fresh:
            created = datetime.now(UTC).isoformat(timespec="seconds")
            self.db.executescript(
                f"BEGIN; {_SCHEMA} INSERT INTO meta (key, value) VALUES ('schema_version', '{SCHEMA_VERSION}'), "
                f"('created', '{created}'); COMMIT;"
            )
        else:  # tables added to this schema version since the database was made
            self.db.executescript(_SCHEMA)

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

    def _insert(self, rows: typing.Sequence[Row], replace: bool = False) -> None:
        if not rows:
            return
        columns = len(dataclasses.fields(rows[0]))  # type: ignore[arg-type]
        verb = "INSERT OR REPLACE" if replace else "INSERT"
        self.db.executemany(
            f"{verb} INTO {rows[0].table} VALUES ({', '.join('?' * columns)})", [r.to_sql() for r in rows]
        )

    def add(self, record: ObjectRecord) -> None:
        """Store one object and all its rows in one transaction (a no-op if it is already stored)."""
        if record.name in self.finished():
            return
        with self.db:
            self._insert([record.row()])
            for rows in (
                record.candidates,
                record.trials,
                record.refinements,
                record.refinement_errors,
                record.verification_trials,
            ):
                self._insert(rows)

    def put(self, rows: typing.Sequence[RobustnessRow | TransferRow | ViewRow]) -> None:
        """Insert or replace rows of a table written after the run (robustness, transfer, views), in one
        transaction."""
        with self.db:
            self._insert(rows, replace=True)

    def read(self, row_type: type[R]) -> list[R]:
        """Every row of ``row_type``'s table, typed, in primary-key order."""
        cursor = self.db.execute(f"SELECT * FROM {row_type.table} ORDER BY {row_type.order}")
        return [row_type.from_sql(values) for values in cursor]

    def content(self, include_timings: bool = False) -> dict[str, list[dict[str, Any]]]:
        """All result tables as column dictionaries (timings dropped unless asked): what two runs with the same
        seed must share."""
        content = {}
        for row_type in RESULT_TABLES:
            cursor = self.db.execute(f"SELECT * FROM {row_type.table} ORDER BY {row_type.order}")
            names = [d[0] for d in cursor.description]
            rows = [dict(zip(names, values, strict=True)) for values in cursor]
            if not include_timings:
                rows = [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]
            content[row_type.table] = rows
        return content
