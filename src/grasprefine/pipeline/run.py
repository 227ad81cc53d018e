"""``grasprefine run``: the whole experiment, resumable, on one machine or a Ray cluster.

objects → render → label → candidate trials → classification → refinement of a failed candidate (each
refiner) → verification → results database → report. Each finished object is committed at once; running the
same command again skips the stored objects, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
from tqdm import tqdm

from grasprefine.evaluation import ObjectClass
from grasprefine.objects import dataset_objects as folder_objects
from grasprefine.objects.urdfs import URDF_COUNT
from grasprefine.pipeline.config import RunConfig, config_from_dict
from grasprefine.pipeline.executors import RayExecutor, make_executor
from grasprefine.store import (
    ObjectRecord,
    ObjectRow,
    RefinementErrorRow,
    ResultsFileError,
    ResultStore,
    check_results_file,
)
from grasprefine.versions import changed, versions

RESULTS_FILE = "results.sqlite"
CONFIG_FILE = "config.json"


def dataset_objects(config: RunConfig) -> list[str]:
    """The run's objects: ``objects`` of the dataset (``urdfs``, a folder of URDF objects or of meshes) drawn with
    ``sample_seed``, in dataset order."""
    if config.dataset == "urdfs":
        names = [f"urdfs:{i}" for i in range(URDF_COUNT)]
    elif not Path(config.dataset).expanduser().is_dir():
        raise ValueError(f"dataset {config.dataset!r} is neither 'urdfs' nor a folder")
    else:
        names = folder_objects(config.dataset)
    if config.objects is None or config.objects >= len(names):
        return names
    chosen = np.random.default_rng(config.sample_seed).choice(len(names), size=config.objects, replace=False)
    return [names[i] for i in sorted(chosen)]


class RunFolderError(ValueError):
    """A folder is not a usable run: no results database, or no or an unreadable saved configuration."""


@dataclass(frozen=True)
class Run:
    """An open run folder: its results database and the configuration it was run with.

    Use as a context manager (the store is closed on exit), or call :meth:`close`.
    """

    folder: Path
    config: RunConfig
    store: ResultStore

    def close(self) -> None:
        """Close the results database."""
        self.store.close()

    def __enter__(self) -> Run:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


def open_run(folder: Path) -> Run:
    """Open the finished (or partial) run in ``folder``, without writing to it.

    Raises:
        RunFolderError: the folder is missing or holds no results database; the database has no saved
            configuration, or one this grasprefine cannot read; ``config.json`` is missing, unreadable, not
            JSON, or differs from it.
            The results database is not one, is damaged, another program's or of another schema version.
    """
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such run folder")
    results = folder / RESULTS_FILE
    if not results.exists():
        raise RunFolderError(f"{folder} holds no {RESULTS_FILE}: not a run folder")
    try:
        if not check_results_file(results):
            raise RunFolderError(f"{results}: an empty database, not a run's results")
    except ResultsFileError as error:
        raise RunFolderError(str(error)) from None
    store = ResultStore(results, checked=True)
    try:
        saved = store.meta("config")
        if saved is None:
            raise RunFolderError(f"{results} holds no saved configuration")
        try:
            config = config_from_dict(json.loads(saved))
        except (ValueError, TypeError) as error:
            raise RunFolderError(f"{results}: saved configuration not readable here: {error}") from None
        check_config_file(folder, saved)
    except BaseException:
        store.close()
        raise
    return Run(folder, config, store)


def check_config_file(folder: Path, saved: str) -> None:
    """Check that ``folder/config.json`` is there, readable, JSON, and the configuration ``saved`` in the results.

    Raises:
        RunFolderError: naming ``config.json`` and what is wrong with it.
    """
    path = folder / CONFIG_FILE
    if not path.exists():
        raise RunFolderError(f"{path}: missing (a run folder holds it beside {RESULTS_FILE})")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
        raise RunFolderError(f"{path}: unreadable ({reason})") from None
    try:
        written = json.loads(text)
    except json.JSONDecodeError as error:
        raise RunFolderError(f"{path}: not valid JSON ({error})") from None
    if written != json.loads(saved):
        raise RunFolderError(f"{path} differs from the configuration saved in {RESULTS_FILE}")


def summary_line(record: ObjectRecord) -> str:
    """One line per finished object: its class, its candidates, and each refiner's outcome."""
    line = f"{record.name}: {record.object_class}"
    if record.candidates:
        line += f", {sum(c.success for c in record.candidates)}/{len(record.candidates)} candidates succeed"
        robust = [c.robust_p for c in record.candidates if c.robust_p is not None]
        if robust:  # the robust objective classifies by robust success, not by the N trials
            line += f" in all N trials, best robust success p = {max(robust):.2f}"
    for r in record.refinements:
        verdict = "verified success" if r.verified_success else "no verified success"
        first = "never" if r.trials_to_first_success is None else f"after {r.trials_to_first_success}"
        line += f"; {r.refiner}: {verdict}, first success {first}, {r.trials_used} trials used"
    for e in record.refinement_errors:
        line += f"; {e.refiner}: error ({e.error})"
    if record.reason:
        line += f" ({record.reason})"
    return line


@dataclass(frozen=True)
class RunErrors:
    """What failed in a run: objects recorded as errors, and refinements whose refiner raised."""

    objects: int
    refinements: int

    def __bool__(self) -> bool:
        return bool(self.objects or self.refinements)

    def __str__(self) -> str:
        return f"{self.objects} object(s) and {self.refinements} refinement(s) errored"

    @staticmethod
    def of(store: ResultStore) -> RunErrors:
        """The errors stored in a run's database."""
        objects = sum(o.object_class is ObjectClass.ERROR for o in store.read(ObjectRow))
        return RunErrors(objects, len(store.read(RefinementErrorRow)))


def run_experiment(
    config: RunConfig,
    out: Path,
    workers: int | None = None,
    executor: str = "local",
    ray_address: str | None = None,
    echo: Callable[[str], None] = print,
    report: bool = True,
    warn: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
) -> Path:
    """Run (or resume) the experiment into ``out``; returns the results database's path. ``echo`` gets a line per
    finished object (when progress bars are off), ``warn`` what the user should know about the run as a whole.

    Raises:
        ValueError: ``out`` holds a run with a different configuration, or the dataset is unusable.
    """
    out.mkdir(parents=True, exist_ok=True)
    store = ResultStore(out / RESULTS_FILE)
    try:
        settings = json.dumps(config.to_dict(), sort_keys=True)
        saved = store.meta("config")
        if saved is not None:
            check_config_file(out, saved)
            if _settings_of(saved) != settings:
                raise ValueError(f"{out} holds a run with other settings; resume it with its own, or use a new --out")
            _warn_of_other_versions(store.meta("versions"), warn)
        else:
            store.set_meta("versions", json.dumps(versions()))
        # config.json first and whole (a kill leaves the old file or the new one), then the database's copy.
        written = out / f".{CONFIG_FILE}.partial"
        written.write_text(json.dumps(config.to_dict(), indent=2) + "\n")
        written.replace(out / CONFIG_FILE)
        store.set_meta("config", settings)
        names = dataset_objects(config)
        done = store.finished()
        jobs = [(position, name) for position, name in enumerate(names) if name not in done]
        if done:
            echo(f"resuming: {len(names) - len(jobs)} of {len(names)} objects already stored")
        runner = make_executor(executor, workers, ray_address)
        counts: Counter[str] = Counter()
        quiet = not sys.stderr.isatty()
        # One bar per stage: candidate evaluation (every object), then refinement (the objects that need it;
        # its total grows as evaluations reveal them). Both advance as objects finish.
        evaluated = tqdm(total=len(jobs), desc="evaluate", unit="obj", disable=quiet, file=sys.stderr, position=0)
        refined = tqdm(total=0, desc="refine  ", unit="obj", disable=quiet, file=sys.stderr, position=1)
        with evaluated, refined:
            for record in runner.run(jobs, config):
                store.add(record)
                counts[record.object_class] += 1
                evaluated.set_postfix({k: v for k, v in sorted(counts.items())}, refresh=False)
                evaluated.update()
                if record.refinements:
                    refined.total += 1
                    refined.update()
                if quiet:
                    echo(summary_line(record))
                else:
                    evaluated.write(summary_line(record))
        if isinstance(runner, RayExecutor):
            runner.shutdown()
    finally:
        store.close()
    if report:
        from grasprefine.report import write_report

        write_report(out)
    return out / RESULTS_FILE


def _warn_of_other_versions(recorded: str | None, warn: Callable[[str], None]) -> None:
    """Say so when a run is resumed under other library versions than it started with (its stored and cached
    trials came from the other ones)."""
    if recorded is None:
        return
    moved = changed(json.loads(recorded))
    if moved:
        listed = ", ".join(f"{name} {before} → {now}" for name, (before, now) in moved.items())
        warn(f"warning: this run started under other versions ({listed}); its stored trials are from those")


def _settings_of(saved: str) -> str | None:
    """A stored run's settings as the current :class:`RunConfig` writes them (settings added since it was made at
    their defaults), so that a run made by an older version resumes; None when they no longer load."""
    try:
        return json.dumps(config_from_dict(json.loads(saved)).to_dict(), sort_keys=True)
    except (ValueError, TypeError):
        return None
