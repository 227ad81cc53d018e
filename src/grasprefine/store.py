"""The results database of a run: one SQLite file, written one object per transaction, read as typed rows.

Every table is defined once, by its row dataclass: its columns are the row's fields, in order, named after them
(a field's ``column`` metadata names another column: :attr:`ObjectRow.object_class` is column ``class``) and typed
by their type hints (``str`` TEXT, ``int`` and ``bool`` INTEGER, ``float`` REAL, ``bytes`` BLOB, tuples and
dictionaries TEXT holding JSON; NOT NULL unless the hint admits None); its primary key is the row's
``primary_key``. Each row's docstring documents its fields, with units; :data:`SCHEMA` is the SQL that creates the
tables. The tables (schema version 6, ``meta.schema_version``):

* ``meta`` (:class:`MetaRow`): ``schema_version``, ``config`` (the run's configuration as JSON), ``created``,
  ``versions`` (grasprefine's and the result-moving libraries' versions when the run started, JSON;
  :mod:`grasprefine.versions`).
* ``objects`` (:class:`ObjectRow`): one row per finished object: its class, stage timings (the objective's own
  judging of the candidates among them) and overhead image.
* ``candidates`` (:class:`CandidateRow`): the labeller's candidates with their N-trial result and, under the
  ``robust`` objective, their sequential robust estimate (those it made: a run judges only the candidates it
  needs, ``RunConfig.judging``).
* ``trials`` (:class:`TrialRow`): every trial of every candidate, with the phase that lost the object.
* ``refinements`` (:class:`RefinementRow`): one refiner on one object, from its result
  (:meth:`RefinementRow.of`), with the robust verification under ``robust``.
* ``refinement_errors`` (:class:`RefinementErrorRow`): a refiner that raised on an object (the object's other
  refiners are kept).
* ``verification_trials`` (:class:`VerificationTrialRow`): the fresh trials of each refined grasp (under
  ``robust`` the fresh uncertainty samples).
* ``robustness`` (:class:`RobustnessRow`): written by ``grasprefine robustness``, one row per grasp kind
  (:data:`START`, :data:`GEOMETRIC`, :func:`refined_kind`) of each refined object.
* ``transfer`` (:class:`TransferRow`): written by ``grasprefine transfer``: each refinement's start
  (:data:`START`) and refined grasp (:data:`REFINED`) re-run in another model.
* ``views`` (:class:`ViewRow`): written by the fidelity commands; the overhead view that maps an object's grasps
  to the world (:mod:`grasprefine.fidelity.views`).

An object's rows are committed together, so a run killed at any moment holds whole objects only; a resumed
run skips the objects already present. A database of version 3, 4 or 5 is upgraded in place, in one
transaction, when it is opened (:data:`RENAMED_IN_4`, :data:`ADDED`); a version-3 one keeps its looser columns,
which let the rectangles, the refinements' scores and counts, and the single-column keys be NULL (grasprefine
writes no NULL there); the trials of one older than 5 have no ``lost_in`` and the objects of one older than 6 no
``seconds_judge`` (NULL: not recorded then).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import sqlite3
import types
import typing
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from grasprefine.evaluation import ObjectClass
from grasprefine.types import GraspRect, SearchCounts

if TYPE_CHECKING:
    from grasprefine.agents.base import RefinementResult

SCHEMA_VERSION = 6

UPGRADABLE_VERSIONS = (3, 4, 5)
"""The older schema versions an open upgrades in place to :data:`SCHEMA_VERSION`."""

RENAMED_IN_4 = {
    "refinements": {"verify_low": "verify_ci_low", "verify_high": "verify_ci_high"},
    "robustness": {"probability": "p", "low": "ci_low", "high": "ci_high"},
    "transfer": {"trials": "samples", "success": "holds"},
}
"""The columns schema version 4 renamed, by table: version 3's name → version 4's."""

ADDED = {
    5: {"trials": ("lost_in",), "verification_trials": ("lost_in",)},
    6: {"objects": ("seconds_judge",)},
}
"""The columns each schema version added, by table (nullable: NULL in the rows of an upgraded database)."""

START = "start"
"""The grasp kind of the failed candidate the refiners started from."""
GEOMETRIC = "geometric"
"""The grasp kind of an object's best geometric candidate."""
REFINED = "refined"
"""The grasp kind of a refiner's refined grasp (in ``robustness`` rows followed by the refiner:
:func:`refined_kind`)."""


def refined_kind(refiner: str) -> str:
    """The grasp kind of ``refiner``'s refined grasp, naming the refiner (``refined:REFINER``)."""
    return f"{REFINED}:{refiner}"


TIMING_COLUMNS = {
    "seconds_setup",
    "seconds_label",
    "seconds_trials",
    "seconds_judge",
    "seconds_refine",
    "finished_at",
    "wall_s",
}
"""Columns that measure time and differ between otherwise identical runs."""

RECT_FIELDS = ("x", "y", "theta", "w")
"""The columns of a grasp rectangle, after an optional prefix (``start_``, ``best_``)."""

COLUMN = "column"
"""The key of a field's metadata that names its column when that is not the field's name."""


def rect_columns(rect: GraspRect, prefix: str = "") -> dict[str, float]:
    """The columns ``{prefix}x … {prefix}w`` of ``rect`` (pixels, degrees)."""
    return {f"{prefix}{k}": v for k, v in zip(RECT_FIELDS, rect.as_tuple(), strict=True)}


def _rect(row: Any, prefix: str = "") -> GraspRect:
    return GraspRect(*(getattr(row, f"{prefix}{k}") for k in RECT_FIELDS))


_SQL_TYPES: tuple[tuple[type, str], ...] = (
    (int, "INTEGER"),
    (float, "REAL"),
    (str, "TEXT"),
    (bytes, "BLOB"),
    (tuple, "TEXT"),
    (dict, "TEXT"),
)
"""Python types (a hint's class or a subclass, such as ``bool`` or an enumeration of strings, or its generic origin)
→ the SQL type of their column."""


@dataclass(frozen=True)
class Column:
    """One column of a row's table.

    Attributes:
        attribute: the row's field it holds.
        name: its SQL name.
        kind: the field's type without None (the generic origin for ``tuple[...]``, ``dict[...]``).
        sql_type: TEXT, INTEGER, REAL or BLOB.
        nullable: whether the field's hint admits None (else the column is NOT NULL).
    """

    attribute: str
    name: str
    kind: type
    sql_type: str
    nullable: bool

    @staticmethod
    def of(f: dataclasses.Field[Any], hint: Any) -> Column:
        """The column of dataclass field ``f`` with resolved type hint ``hint``."""
        nullable = isinstance(hint, types.UnionType) and type(None) in typing.get_args(hint)
        if nullable:
            (hint,) = (arg for arg in typing.get_args(hint) if arg is not type(None))
        kind = typing.get_origin(hint) or hint
        sql_types = [sql for python, sql in _SQL_TYPES if isinstance(kind, type) and issubclass(kind, python)]
        if not sql_types:
            raise TypeError(f"field {f.name}: no SQL type for its type hint {hint}")
        return Column(f.name, f.metadata.get(COLUMN, f.name), kind, sql_types[0], nullable)

    def ddl(self) -> str:
        """The column's definition in ``CREATE TABLE``."""
        return f"{self.name} {self.sql_type}{'' if self.nullable else ' NOT NULL'}"

    def to_sql(self, value: Any) -> Any:
        """A field value as SQLite stores it: booleans as 0/1, enumerations as their value, tuples and
        dictionaries as JSON."""
        if value is None:
            return None
        if self.kind is bool:
            return int(value)
        if issubclass(self.kind, enum.Enum):
            return value.value
        if self.kind in (tuple, dict):
            return json.dumps(value)
        return value

    def from_sql(self, value: Any) -> Any:
        """The field value of a stored one (see :meth:`to_sql`)."""
        if value is None:
            return None
        if self.kind is bool:
            return bool(value)
        if issubclass(self.kind, enum.Enum):
            return self.kind(value)
        if self.kind is tuple:
            return tuple(json.loads(value))
        if self.kind is dict:
            return json.loads(value)
        return value


@functools.cache
def columns(row_type: type[Row]) -> tuple[Column, ...]:
    """The columns of ``row_type``'s table, in field order."""
    hints = typing.get_type_hints(row_type)
    return tuple(Column.of(f, hints[f.name]) for f in dataclasses.fields(row_type))  # type: ignore[arg-type]


class Row:
    """A typed row of one table: the dataclass fields are the columns (see the module's docstring).

    Class attributes:
        table: the table's name.
        primary_key: the fields of its primary key.
        order: the fields the table is read in order of (empty: its primary key).
    """

    table: ClassVar[str]
    primary_key: ClassVar[tuple[str, ...]]
    order: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def column_names(cls, fields: typing.Iterable[str] | None = None) -> str:
        """The SQL names of the columns of ``fields`` (default: all, in field order), comma-separated."""
        mine = columns(cls)
        if fields is not None:
            by_field = {c.attribute: c for c in mine}
            mine = tuple(by_field[name] for name in fields)
        return ", ".join(c.name for c in mine)

    @classmethod
    def create_sql(cls) -> str:
        """The table's ``CREATE TABLE IF NOT EXISTS`` statement."""
        parts = [c.ddl() for c in columns(cls)] + [f"PRIMARY KEY ({cls.column_names(cls.primary_key)})"]
        return f"CREATE TABLE IF NOT EXISTS {cls.table} (\n    " + ",\n    ".join(parts) + "\n)"

    @classmethod
    def select_sql(cls) -> str:
        """The query of every row, by column name, in :attr:`order`."""
        order = cls.column_names(cls.order or cls.primary_key)
        return f"SELECT {cls.column_names()} FROM {cls.table} ORDER BY {order}"

    @classmethod
    def insert_sql(cls, verb: str = "INSERT") -> str:
        """The statement inserting one row, by column name, with ``verb`` (``INSERT``, ``INSERT OR REPLACE``)."""
        return f"{verb} INTO {cls.table} ({cls.column_names()}) VALUES ({', '.join('?' * len(columns(cls)))})"

    def to_sql(self) -> tuple[Any, ...]:
        """The column values as SQLite stores them, in column order."""
        return tuple(c.to_sql(getattr(self, c.attribute)) for c in columns(type(self)))

    @classmethod
    def from_sql(cls, values: typing.Sequence[Any]) -> Any:
        """The row of SQLite column values in column order (see :meth:`to_sql`)."""
        return cls(**{c.attribute: c.from_sql(v) for c, v in zip(columns(cls), values, strict=True)})


class RectRow(Row):
    """A row holding one grasp rectangle in its columns ``x``, ``y`` (pixels), ``theta`` (degrees), ``w``
    (pixels)."""

    @property
    def rect(self) -> GraspRect:
        """The rectangle."""
        return _rect(self)


@dataclass(frozen=True)
class MetaRow(Row):
    """One value about the run (``meta``): ``key`` names it, ``value`` is text (JSON for structured values)."""

    table: ClassVar[str] = "meta"
    primary_key: ClassVar[tuple[str, ...]] = ("key",)
    key: str
    value: str


@dataclass(frozen=True)
class ObjectRow(Row):
    """One finished object (``objects``).

    Attributes:
        name: the object's specification.
        position: its index in the run's object list (the table's read order).
        object_class: its :class:`~grasprefine.evaluation.ObjectClass` (column ``class``).
        reason: the error, exclusion or no-candidate reason ("" without one).
        min_width_m: narrowest top-view width, metres (None on error).
        candidates: how many candidates the labeller proposed.
        seconds_setup, seconds_label, seconds_trials, seconds_judge, seconds_refine: wall time of each stage,
            seconds (None: the stage did not run). ``seconds_judge`` is the objective's own judging of the
            candidates beyond their N trials, e.g. the robust estimates: None under ``paper``, and in the rows of a
            database older than schema version 6.
        image_png: the overhead RGB image, PNG bytes (None on error).
        finished_at: when the object was stored, ISO 8601 in UTC.
    """

    table: ClassVar[str] = "objects"
    primary_key: ClassVar[tuple[str, ...]] = ("name",)
    order: ClassVar[tuple[str, ...]] = ("position",)
    name: str
    position: int
    object_class: ObjectClass = field(metadata={COLUMN: "class"})
    reason: str
    min_width_m: float | None
    candidates: int
    seconds_setup: float | None
    seconds_label: float | None
    seconds_trials: float | None
    seconds_judge: float | None
    seconds_refine: float | None
    image_png: bytes | None
    finished_at: str


@dataclass(frozen=True)
class CandidateRow(RectRow):
    """A labeller candidate (``candidates``).

    Attributes:
        object: the object.
        idx: the candidate's index among the object's candidates.
        x, y, theta, w: its rectangle (pixels, degrees, pixels).
        features: the labeller's features of it (JSON), its ``provenance`` among them.
        success: it succeeded in all the run's N trials.
        score: its mean score over them.
        robust_samples, robust_successes, robust_p, robust_mean_score: under the ``robust`` objective its
            sequential robust estimate: uncertainty samples, successes, p = successes / samples and mean score
            (None under ``paper``, and for a candidate a run did not need to judge: ``RunConfig.judging``).
    """

    table: ClassVar[str] = "candidates"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "idx")
    object: str
    idx: int
    x: float
    y: float
    theta: float
    w: float
    features: dict[str, Any]
    success: bool
    score: float
    robust_samples: int | None = None
    robust_successes: int | None = None
    robust_p: float | None = None
    robust_mean_score: float | None = None


@dataclass(frozen=True)
class TrialRow(Row):
    """One trial of one candidate (``trials``).

    Attributes:
        object, candidate, trial: the object, the candidate's index and the trial's.
        success, outcome: whether the trial succeeded, and its outcome.
        rotation_deg: the object's rotation during the lift, degrees.
        score: the trial's score.
        lift_m: how far the object rose, metres.
        sim_error: the simulator's error (None without one).
        lost_in: the phase of the trial that lost the object (``TrialResult.lost_in``; None for a success, a
            simulation error, or a row of a database made before schema version 5).
    """

    table: ClassVar[str] = "trials"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "candidate", "trial")
    object: str
    candidate: int
    trial: int
    success: bool
    outcome: str
    rotation_deg: float
    score: float
    lift_m: float
    sim_error: str | None
    lost_in: str | None = None


@dataclass(frozen=True)
class RefinementRow(SearchCounts, Row):
    """One refiner on one object (``refinements``); :meth:`of` makes it from the refiner's result. Its first
    columns are what the search spent (:class:`~grasprefine.types.SearchCounts`: ``trials_used``,
    ``trials_to_first_success``, ``evaluations``, ``cache_hits``, ``wall_s``; under ``robust`` a first success
    is a robust success, on its confirmation samples when confirmed).

    Attributes:
        object, refiner: the object and the refiner's name.
        start_x … start_w: the failed candidate the refinement started from (pixels, degrees, pixels).
        best_x … best_w: the best grasp it found.
        start_score, best_score: their mean scores in the search (``robust``: over their estimates' samples).
        solved: the search met the stop rule.
        verified_success: the best grasp succeeded in N fresh trials (``robust``: its fresh estimate reaches p*).
        verified_score: the best grasp's mean score in its verification (None: not verified).
        episode_rewards: the average reward of each episode (episodic refiners; empty otherwise).
        episode_series: the refiner's other per-episode series, by name (``episode_td_losses``,
            ``episode_epsilons``).
        objective: the objective of the search (``paper`` or ``robust``).
        centre_trials_used: samples simulated by the centre phase (``robust``; outside ``trials_used``).
        verify_samples, verify_successes, verify_p, verify_ci_low, verify_ci_high: the robust verification:
            fresh samples, successes, p = successes / samples and its Wilson interval at the run's confidence (95 %
            by default; None under ``paper``).
    """

    table: ClassVar[str] = "refinements"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "refiner")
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
    episode_rewards: tuple[float, ...]
    episode_series: dict[str, list[float | None]]
    objective: str
    centre_trials_used: int
    verify_samples: int | None = None
    verify_successes: int | None = None
    verify_p: float | None = None
    verify_ci_low: float | None = None
    verify_ci_high: float | None = None

    @property
    def start(self) -> GraspRect:
        """The failed candidate the refinement started from."""
        return _rect(self, "start_")

    @property
    def best(self) -> GraspRect:
        """The best grasp the refinement found."""
        return _rect(self, "best_")

    @staticmethod
    def of(result: RefinementResult) -> RefinementRow:
        """The row of a refiner's result (its verification's columns from
        :attr:`~grasprefine.agents.base.RefinementResult.verification_record`)."""
        verification = result.verification
        return RefinementRow(
            object=result.object,
            refiner=result.refiner,
            **rect_columns(result.start, "start_"),
            **rect_columns(result.best, "best_"),
            start_score=result.start_result.score,
            best_score=result.best_result.score,
            solved=result.solved,
            verified_success=result.verified_success,
            verified_score=None if verification is None else verification.score,
            **SearchCounts.values_of(result),
            episode_rewards=tuple(result.episode_rewards),
            episode_series={
                "episode_td_losses": list(result.episode_td_losses),
                "episode_epsilons": list(result.episode_epsilons),
            },
            objective=str(result.objective),
            centre_trials_used=result.centre_trials_used,
            **result.verification_record,
        )


@dataclass(frozen=True)
class RefinementErrorRow(Row):
    """A refiner that raised on an object (``refinement_errors``): ``error`` is the exception's type and
    message."""

    table: ClassVar[str] = "refinement_errors"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "refiner")
    object: str
    refiner: str
    error: str


@dataclass(frozen=True)
class VerificationTrialRow(Row):
    """One fresh trial of a refinement's best grasp (``verification_trials``; under ``robust`` one fresh
    uncertainty sample): its index, success, outcome, the object's rotation during the trial (degrees), its score
    and the phase that lost the object (as :attr:`TrialRow.lost_in`)."""

    table: ClassVar[str] = "verification_trials"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "refiner", "trial")
    object: str
    refiner: str
    trial: int
    success: bool
    outcome: str
    rotation_deg: float
    score: float
    lost_in: str | None = None


@dataclass(frozen=True)
class RobustnessRow(RectRow):
    """A grasp's robust success under the robustness perturbations (``robustness``).

    Attributes:
        object: the object.
        grasp: the grasp's kind: :data:`START`, :data:`GEOMETRIC` or :func:`refined_kind` of a refiner.
        x, y, theta, w: the grasp checked (pixels, degrees, pixels).
        samples, successes: perturbed executions, and those that succeeded.
        p: the robust success, successes / samples.
        ci_low, ci_high: the 95 % Wilson interval of ``p``.
        seed: the seed of the perturbations.
    """

    table: ClassVar[str] = "robustness"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "grasp")
    object: str
    grasp: str
    x: float
    y: float
    theta: float
    w: float
    samples: int
    successes: int
    p: float
    ci_low: float
    ci_high: float
    seed: int


@dataclass(frozen=True)
class TransferRow(Row):
    """A refinement's start or refined grasp re-run in another model (``transfer``).

    Attributes:
        object, refiner: the refinement.
        grasp: :data:`START` (its failed start) or :data:`REFINED` (its refined grasp).
        engine: the other model (a key of :data:`grasprefine.fidelity.transfer.TARGETS`).
        mujoco_success: the grasp succeeded in the run's own engine, MuJoCo unless the run set another (refined:
            verified; start: false, a failed candidate).
        samples, successes: trials in the other model (the run's N, the same seeded perturbations), and those
            that succeeded.
        holds: all ``samples`` succeeded.
        outcomes: each trial's outcome.
    """

    table: ClassVar[str] = "transfer"
    primary_key: ClassVar[tuple[str, ...]] = ("object", "refiner", "grasp", "engine")
    object: str
    refiner: str
    grasp: str
    engine: str
    mujoco_success: bool
    successes: int
    samples: int
    holds: bool
    outcomes: tuple[str, ...]


@dataclass(frozen=True)
class ViewRow(Row):
    """The overhead view of one object as the run's simulator sees it (``views``): what maps its image
    rectangles to world grasps without a physics scene.

    Attributes:
        object: the object.
        camera: the :class:`~grasprefine.types.CameraModel`'s fields.
        arrays_npz: a compressed ``.npz`` of ``depth`` (H × W float32, metres) and ``mask`` (H × W bool).
        settings_digest: the digest of the simulator settings it was rendered with.
        matches_run_image: whether its RGB image equals the one the run stored for the object.
    """

    table: ClassVar[str] = "views"
    primary_key: ClassVar[tuple[str, ...]] = ("object",)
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

TABLES: tuple[type[Row], ...] = (MetaRow, *RESULT_TABLES, RobustnessRow, TransferRow, ViewRow)
"""Every table of the database."""

SCHEMA = "".join(f"{t.create_sql()};\n" for t in TABLES)
"""The SQL that creates every missing table (generated from the rows)."""


@dataclass
class ObjectRecord:
    """Everything a run stores about one object (built by the pipeline's per-object task).

    Attributes:
        name: object specification.
        position: index of the object in the run's object list.
        object_class: the candidate-evaluation class.
        reason: error, exclusion or no-candidate reason.
        min_width_m: narrowest top-view width, metres (None on error).
        seconds: stage timings (``setup``, ``label``, ``trials``, ``judge``, ``refine``), seconds.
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
            s.get("judge"),
            s.get("refine"),
            self.image_png,
            datetime.now(UTC).isoformat(timespec="seconds"),
        )


class ResultsFileError(ValueError):
    """A results database that cannot be used: not an SQLite database, damaged, not grasprefine's, of another
    schema version, or of an upgradable one and not writable. The message starts with the file's path."""


def check_results_file(path: Path) -> bool:
    """Check an existing results database, reading it only; True if it holds grasprefine's tables (of schema
    version :data:`SCHEMA_VERSION`, or one of :data:`UPGRADABLE_VERSIONS`, which :class:`ResultStore` upgrades
    when it opens it), False if it is an empty database (a 0-byte file included), which a new run may fill.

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
        if MetaRow.table in tables:
            version = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    except sqlite3.DatabaseError as error:
        raise ResultsFileError(f"{path}: damaged, or not an SQLite database (SQLite: {error})") from None
    finally:
        db.close()
    if version is None:
        raise ResultsFileError(f"{path}: not a grasprefine results database (its tables: {', '.join(tables)})")
    if version[0] not in {str(v) for v in (SCHEMA_VERSION, *UPGRADABLE_VERSIONS)}:
        *earlier, last = map(str, UPGRADABLE_VERSIONS)
        upgrades = f"{', '.join(earlier)} and {last}" if earlier else last
        raise ResultsFileError(
            f"{path}: results schema version {version[0]}, this grasprefine reads {SCHEMA_VERSION} "
            f"(and upgrades {upgrades})"
        )
    return True


def _upgrade(db: sqlite3.Connection, version: int) -> None:
    """Version ``version`` → :data:`SCHEMA_VERSION` inside the caller's transaction. From 3: the renamed columns
    (:data:`RENAMED_IN_4`; a table that lacks one, made before it existed, is created whole), ``transfer.grasp``
    ``best`` → :data:`REFINED`. From every older version: the columns added since (:data:`ADDED`)."""
    if version == 3:
        for table, renamed in RENAMED_IN_4.items():
            present = {row[1] for row in db.execute(f"PRAGMA table_info({table})")}
            for old, new in renamed.items():
                if old in present:
                    db.execute(f"ALTER TABLE {table} RENAME COLUMN {old} TO {new}")
    for table, added in (item for since, tables in ADDED.items() if since > version for item in tables.items()):
        present = {row[1] for row in db.execute(f"PRAGMA table_info({table})")}
        by_name = {c.name: c for row_type in TABLES if row_type.table == table for c in columns(row_type)}
        for name in added:
            if present and name not in present:
                db.execute(f"ALTER TABLE {table} ADD COLUMN {by_name[name].ddl()}")
    for row_type in TABLES:
        db.execute(row_type.create_sql())
    if version == 3:
        db.execute(f"UPDATE {TransferRow.table} SET grasp = ? WHERE grasp = 'best'", (REFINED,))
    db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))


class ResultStore:
    """The SQLite results database of one run (created if missing; an existing one is checked first by
    :func:`check_results_file`, and nothing is written to a file that fails the check).

    A new database gets its tables and its ``schema_version`` in one transaction, so a run killed while creating
    it leaves an empty database or a whole one; a database of a schema version of :data:`UPGRADABLE_VERSIONS` is
    upgraded to :data:`SCHEMA_VERSION` in one transaction too.
    """

    def __init__(self, path: Path, checked: bool = False) -> None:
        """Open (or create) the database at ``path``; ``checked``: :func:`check_results_file` has just found
        grasprefine's tables in it, and is not repeated.

        Raises:
            ResultsFileError: the check fails, or the database needs upgrading and cannot be written.
        """
        fresh = not checked and (not path.exists() or not check_results_file(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.db = sqlite3.connect(path)
        self.db.execute("PRAGMA journal_mode=WAL")
        if fresh:
            created = datetime.now(UTC).isoformat(timespec="seconds")
            self.db.executescript(
                f"BEGIN; {SCHEMA} INSERT INTO meta (key, value) VALUES ('schema_version', '{SCHEMA_VERSION}'), "
                f"('created', '{created}'); COMMIT;"
            )
            return
        version = int(self.meta("schema_version") or SCHEMA_VERSION)
        if version in UPGRADABLE_VERSIONS:
            self._upgrade(version)
        self.db.executescript(SCHEMA)  # tables added to this schema version since the database was made

    def _upgrade(self, version: int) -> None:
        try:
            with self.db:  # one transaction: committed whole, or rolled back
                self.db.execute("BEGIN IMMEDIATE")
                _upgrade(self.db, version)
        except sqlite3.Error as error:
            self.db.close()
            if not getattr(error, "sqlite_errorname", "").startswith("SQLITE_READONLY"):
                raise
            raise ResultsFileError(
                f"{self.path}: results schema version {version} needs upgrading to {SCHEMA_VERSION} in "
                f"place, which needs write access to the file (SQLite: {error})"
            ) from None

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
            self._insert([MetaRow(key, value)], replace=True)

    def finished(self) -> set[str]:
        """Names of the objects already stored."""
        return {row[0] for row in self.db.execute("SELECT name FROM objects")}

    def _insert(self, rows: typing.Sequence[Row], replace: bool = False) -> None:
        if rows:
            sql = rows[0].insert_sql("INSERT OR REPLACE" if replace else "INSERT")
            self.db.executemany(sql, [r.to_sql() for r in rows])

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
        """Every row of ``row_type``'s table, typed, in its read order."""
        return [row_type.from_sql(values) for values in self.db.execute(row_type.select_sql())]

    def content(self, include_timings: bool = False) -> dict[str, list[dict[str, Any]]]:
        """All result tables as column dictionaries (timings dropped unless asked): what two runs with the same
        seed must share."""
        content = {}
        for row_type in RESULT_TABLES:
            names = [c.name for c in columns(row_type)]
            rows = [dict(zip(names, values, strict=True)) for values in self.db.execute(row_type.select_sql())]
            if not include_timings:
                rows = [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]
            content[row_type.table] = rows
        return content
