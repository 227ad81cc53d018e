"""``grasprefine run``: the whole experiment, resumable, on one machine or a Ray cluster.

objects → render → label → candidate trials → classification → refinement of a failed candidate (each
refiner) → verification → results database. Each finished object is committed at once; running the same
command again skips the stored objects, so an interrupted run resumes where it stopped. The report is written
from the finished folder by :func:`grasprefine.report.write_report` (the ``run`` command calls it).
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grasprefine.differences import differing_settings
from grasprefine.logs import above_bars
from grasprefine.objectives import make_objective
from grasprefine.objects import dataset_objects as folder_objects
from grasprefine.objects.urdfs import URDF_COUNT
from grasprefine.pipeline.config import RunConfig, config_from_dict
from grasprefine.pipeline.executors import RayExecutor, make_executor
from grasprefine.pipeline.folder import CONFIG_FILE, RESULTS_FILE, check_config_file
from grasprefine.store import ObjectRecord, ResultStore
from grasprefine.versions import changed, versions


def dataset_objects(config: RunConfig) -> list[str]:
    """The run's objects: ``objects`` of the dataset (``urdfs``, a folder of URDF objects or of meshes) drawn with
    ``sample_seed``, in dataset order."""
    if config.dataset == "urdfs":
        names = [f"urdfs:{i}" for i in range(URDF_COUNT)]
    elif not Path(config.dataset).expanduser().is_dir():
        raise ValueError(f"dataset {config.dataset!r}: neither 'urdfs' nor a folder")
    else:
        names = folder_objects(config.dataset)
    if config.objects is None or config.objects >= len(names):
        return names
    chosen = np.random.default_rng(config.sample_seed).choice(len(names), size=config.objects, replace=False)
    return [names[i] for i in sorted(chosen)]


def summary_line(record: ObjectRecord) -> str:
    """One line per finished object: its class, its candidates, and each refiner's outcome (its budget spent in
    its objective's :attr:`~grasprefine.objectives.Objective.budget_unit`)."""
    line = f"{record.name}: {record.object_class}"
    if record.candidates:
        line += f", {sum(c.success for c in record.candidates)}/{len(record.candidates)} candidates succeed"
        robust = [c.robust_p for c in record.candidates if c.robust_p is not None]
        if robust:  # the robust objective classifies by robust success, not by the N trials
            trials = len(record.trials) // len(record.candidates)  # every candidate had the run's N trials
            line += f" in all {trials} trials, best robust success p = {max(robust):.2f}"
            if len(robust) < len(record.candidates):  # judged only as far as the run needs (RunConfig.judging)
                line += f" ({len(robust)} of {len(record.candidates)} estimated, as many as the run needs)"
    for r in record.refinements:
        verdict = "verified success" if r.verified_success else "no verified success"
        first = "never" if r.trials_to_first_success is None else f"after {r.trials_to_first_success}"
        unit = make_objective(r.objective).budget_unit
        line += f"; {r.refiner}: {verdict}, first success {first}, {r.trials_used} {unit} used"
    for e in record.refinement_errors:
        line += f"; {e.refiner}: error ({e.error})"
    if record.reason:
        line += f" ({record.reason})"
    return line


def run_experiment(
    config: RunConfig,
    out: Path,
    workers: int | None = None,
    executor: str = "local",
    ray_address: str | None = None,
    echo: Callable[[str], None] = print,
    warn: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
) -> Path:
    """Run (or resume) the experiment into ``out``; returns the results database's path. ``echo`` gets a line per
    finished object (when progress bars are off), ``warn`` what the user should know about the run as a whole.

    Raises:
        ValueError: ``out`` holds a run with a different configuration, or the dataset is unusable (refused
            before ``out`` is made, so that the command fixed can run there).
    """
    names = dataset_objects(config)
    out.mkdir(parents=True, exist_ok=True)
    store = ResultStore(out / RESULTS_FILE)
    try:
        settings = json.dumps(config.to_dict(), sort_keys=True)
        saved = store.meta("config")
        if saved is not None:
            check_config_file(out, saved)
            stored = _settings_of(saved)
            if stored != settings:
                differing = (
                    "" if stored is None else differing_settings(json.loads(stored), json.loads(settings), "in the run")
                )
                named = f" ({differing})" if differing else ""
                raise ValueError(
                    f"{out} holds a run with other settings{named}; resume it with its own, or use a new --out"
                )
            _check_physics(out, store.meta(PHYSICS_KEY), config.sim.digest, warn)
            _warn_of_other_versions(store.meta("versions"), warn)
        else:
            store.set_meta("versions", json.dumps(versions()))
        store.set_meta(PHYSICS_KEY, config.sim.digest)
        # config.json first and whole (a kill leaves the old file or the new one), then the database's copy.
        written = out / f".{CONFIG_FILE}.partial"
        written.write_text(json.dumps(config.to_dict(), indent=2) + "\n")
        written.replace(out / CONFIG_FILE)
        store.set_meta("config", settings)
        done = store.finished()
        jobs = [(position, name) for position, name in enumerate(names) if name not in done]
        if done:
            echo(f"resuming: {len(names) - len(jobs)} of {len(names)} objects already stored")
        if config.objects is not None and config.objects > len(names):
            warn(
                f"dataset {config.dataset!r} holds {len(names)} object(s), fewer than the {config.objects} asked: "
                "the run takes them all"
            )
        runner = make_executor(executor, workers, ray_address)
        counts: Counter[str] = Counter()
        quiet = not sys.stderr.isatty()
        # One bar per stage: candidate evaluation (every object), then refinement (the objects that need it;
        # its total grows as evaluations reveal them). Both advance as objects finish.
        evaluated = tqdm(total=len(jobs), desc="evaluate", unit="obj", disable=quiet, file=sys.stderr, position=0)
        refined = tqdm(total=0, desc="refine  ", unit="obj", disable=quiet, file=sys.stderr, position=1)
        with evaluated, refined, above_bars():  # the workers' warnings come to this process (executors)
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
    return out / RESULTS_FILE


PHYSICS_KEY = "sim_digest"
"""The results database's record of the simulator settings' digest its trials were made under."""


def _check_physics(out: Path, recorded: str | None, digest: str, warn: Callable[[str], None]) -> None:
    """Refuse to resume a run whose trials were simulated under other physics than its settings give now (a
    world's or gripper's definition changed in code: the same names, other numbers); warn where the run is
    older than that record and cannot be checked.

    Raises:
        ValueError: the recorded digest differs from ``digest``.
    """
    if recorded is None:
        warn(
            f"warning: {out} does not record the physics it was simulated under (an older run); resuming as if "
            "it were today's"
        )
    elif recorded != digest:
        raise ValueError(
            f"{out} was simulated under other physics (simulator digest {recorded}; its settings give {digest} "
            "with this version): its results would mix with new ones; use a new --out"
        )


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
