"""The numbers of a run's report, computed from its results database alone.

Every rate names its denominator: the refinements of one refiner are the objects chosen for refinement
(``refine = ungraspable``: the objects ungraspable by geometry, the paper's metric; ``refine = failed``: also
the graspable objects with a failed candidate), errored refinements included.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grasprefine.evaluation import ObjectClass
from grasprefine.fidelity.robustness import refiner_robustness
from grasprefine.fidelity.transfer import TransferRate
from grasprefine.labeling.candidate import FALLBACK, STRICT
from grasprefine.pipeline import RefineMode, Run, RunConfig, open_run
from grasprefine.stats import wilson_interval
from grasprefine.store import (
    GEOMETRIC,
    START,
    CandidateRow,
    ObjectRow,
    RefinementErrorRow,
    RefinementRow,
    RobustnessRow,
    TransferRow,
    refined_kind,
)


@dataclass(frozen=True)
class Table:
    """A table for the report, rendered to Markdown and HTML alike."""

    headers: list[str]
    rows: list[list[Any]]

    @classmethod
    def of(cls, records: Sequence[dict[str, Any]]) -> Table:
        """The table of ``records``, one ``{header: value}`` per row, every column's header beside its value; the
        headers are the first record's keys, in order (no records: an empty table, which the report leaves out).

        Raises:
            ValueError: a record's headers differ from the first's.
        """
        headers = list(records[0]) if records else []
        for record in records:
            if list(record) != headers:
                raise ValueError(f"a row's columns {list(record)} differ from the table's {headers}")
        return cls(headers, [list(record.values()) for record in records])

    def markdown(self) -> str:
        """GitHub-flavoured Markdown ("" for a table without columns)."""
        if not self.headers:
            return ""
        lines = ["| " + " | ".join(self.headers) + " |", "|" + "---|" * len(self.headers)]
        lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in self.rows]
        return "\n".join(lines)

    def html(self) -> str:
        """An HTML table (cells escaped; "" for a table without columns)."""
        from html import escape

        if not self.headers:
            return ""

        head = "".join(f"<th>{escape(h)}</th>" for h in self.headers)
        body = "".join("<tr>" + "".join(f"<td>{escape(cell(v))}</td>" for v in row) + "</tr>" for row in self.rows)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def cell(value: Any) -> str:
    """A table cell: None as "–", whole numbers without decimals, others with 3 significant digits below 100
    and one decimal from 100 on (196.5 stays 196.5, 999.5 stays 999.5)."""
    if value is None:
        return "–"
    if isinstance(value, float):
        if value.is_integer():
            return f"{value:,.0f}"
        return f"{value:.3g}" if abs(value) < 100 else f"{value:,.1f}"
    return str(value).replace("|", "\\|")


def fallback_only(candidates: list[CandidateRow]) -> frozenset[str]:
    """The objects all of whose candidates are ``fallback`` ones (none passed the published checks)."""
    provenances: dict[str, set[str]] = {}
    for candidate in candidates:
        provenances.setdefault(candidate.object, set()).add(candidate.features.get("provenance", STRICT))
    return frozenset(name for name, kinds in provenances.items() if kinds == {FALLBACK})


def left_unjudged(candidates: list[CandidateRow]) -> int:
    """Candidates without an estimate of the objective's own in objects where some candidate has one: those a
    run judging only the candidates it needs (``RunConfig.judging``) did not estimate."""
    estimated = {c.object for c in candidates if c.robust_samples is not None}
    return sum(c.object in estimated and c.robust_samples is None for c in candidates)


def rate(successes: int, total: int) -> str:
    """``"S/T = P % [low, high]"`` with the 95 % Wilson interval, or "0/0" without a denominator."""
    if total == 0:
        return "0/0"
    low, high = wilson_interval(successes, total)
    return f"{successes}/{total} = {100 * successes / total:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


@dataclass(frozen=True)
class RunSummary:
    """What the report says about a run (its typed rows and configuration)."""

    objects: list[ObjectRow]
    refinements: list[RefinementRow]
    refinement_errors: list[RefinementErrorRow]
    config: RunConfig
    robustness: list[RobustnessRow]
    transfer: list[TransferRow]
    fallback_objects: frozenset[str] = frozenset()
    """Objects without a candidate by the published checks, labelled by the fallback (``LabelerConfig.fallback``):
    the paper's "no candidates", counted apart although their fallback candidates were tried."""
    versions: dict[str, str] | None = None
    """The versions of grasprefine and the libraries that move its numbers when the run started
    (:mod:`grasprefine.versions`); None for a run made before they were recorded."""
    unjudged_candidates: int = 0
    """Candidates left without the objective's estimate because an earlier one of their object succeeded
    (:func:`left_unjudged`)."""

    @staticmethod
    def load(run: Run) -> RunSummary:
        """Read a run's summary from its open run."""
        store = run.store
        return RunSummary(
            store.read(ObjectRow),
            store.read(RefinementRow),
            store.read(RefinementErrorRow),
            run.config,
            store.read(RobustnessRow),
            store.read(TransferRow),
            fallback_only(candidates := store.read(CandidateRow)),
            None if (recorded := store.meta("versions")) is None else json.loads(recorded),
            left_unjudged(candidates),
        )

    @staticmethod
    def read(folder: Path) -> RunSummary:
        """:meth:`load` the run in ``folder``."""
        with open_run(folder) as run:
            return RunSummary.load(run)

    @property
    def refiners(self) -> list[str]:
        """The run's refiners, in configuration order."""
        return list(self.config.refiners)

    def of(self, refiner: str) -> list[RefinementRow]:
        """The refinements made by ``refiner``."""
        return [r for r in self.refinements if r.refiner == refiner]

    def errors_of(self, refiner: str) -> list[RefinementErrorRow]:
        """The objects on which ``refiner`` raised."""
        return [e for e in self.refinement_errors if e.refiner == refiner]

    def count(self, object_class: ObjectClass) -> int:
        """Objects of one class."""
        return sum(o.object_class is object_class for o in self.objects)

    def class_of(self, name: str) -> ObjectClass:
        """The class of object ``name``."""
        return next(o.object_class for o in self.objects if o.name == name)

    def denominator_note(self) -> str:
        """What the success rates are over, in words."""
        note = (
            "Rates are over the objects each refiner was given (verified successes / refined objects, errored "
            "refinements counted as failures), with 95 % Wilson intervals."
        )
        if self.config.refine == RefineMode.FAILED:
            note += (
                " This run refines every object with a failed candidate (refine = failed), graspable ones "
                "included, so the rate over all refined objects is not the paper's metric; the paper's metric is "
                "the 'rescued' column, over the objects ungraspable by geometry."
            )
        return note

    def headline(self) -> str:
        """The report's first line: the world and objective the results belong to, then what ran on what."""
        config, sim = self.config, self.config.sim
        judge = config.make_objective()
        return (
            f"World `{sim.world}`: {sim.settings.summary}. Objective `{config.objective}`: {judge.meaning}. "
            f"Dataset `{config.dataset}`, {len(self.objects)} objects; gripper "
            f"`{sim.gripper.model}` at {sim.gripper.grip_force:g} N on the `{sim.robot}` mount, engine "
            f"`{sim.engine}`."
        )

    def objects_table(self) -> Table:
        """What the run found per object, once: how many objects fall in each class of the paper's evaluation."""
        hard = self.count(ObjectClass.UNGRASPABLE_GEOMETRY)
        no_candidates = self.count(ObjectClass.NO_CANDIDATES)
        rows: list[list[Any]] = [
            ["objects in the run", len(self.objects)],
            ["excluded: wider than the gripper opens", self.count(ObjectClass.EXCLUDED_TOO_WIDE)],
            ["errors: could not be loaded or simulated (see Errors)", self.count(ObjectClass.ERROR)],
            ["no candidates from the labeller", no_candidates],
        ]
        if self.fallback_objects:
            rows.append(
                [
                    "no candidates by the published checks, fallback candidates tried (counted in the classes below)",
                    len(self.fallback_objects),
                ]
            )
        rows += [
            ["graspable by geometry: some candidate succeeded", self.count(ObjectClass.GRASPABLE)],
            ["ungraspable by geometry: candidates, none succeeded (the refiners' task)", hard],
        ]
        return Table(["objects", "count"], rows)

    def rescue_table(self) -> Table:
        """Per refiner, what a user asks first: how many objects ungraspable by geometry it rescued (verified,
        with the interval: the paper's metric), then (if the run refined more) over all it refined, its median
        cost, how robust its refined grasps are and how they transfer; an unchecked column says so."""
        engines = sorted({r.engine for r in self.transfer})
        every_failed = self.config.refine == RefineMode.FAILED
        unit = self.config.make_objective().budget_unit
        records = []
        for refiner in self.refiners:
            mine, errored = self.of(refiner), self.errors_of(refiner)
            hard = [r for r in mine if self.class_of(r.object) is ObjectClass.UNGRASPABLE_GEOMETRY]
            hard_errors = [e for e in errored if self.class_of(e.object) is ObjectClass.UNGRASPABLE_GEOMETRY]
            record: dict[str, Any] = {
                "refiner": refiner,
                "rescued: verified success / ungraspable by geometry [95 % CI]": (
                    rate(sum(r.verified_success for r in hard), len(hard) + len(hard_errors))
                    if hard or hard_errors
                    else "– (none ungraspable by geometry)"
                ),
            }
            if every_failed:
                record["verified success / all refined objects (graspable ones included) [95 % CI]"] = rate(
                    sum(r.verified_success for r in mine), len(mine) + len(errored)
                )
            paired = refiner_robustness(self.robustness, refiner)
            robust = "not checked"
            if paired.objects:
                objects = f"{paired.objects} object{'s' if paired.objects != 1 else ''}"
                robust = f"{paired.median_p_refined:.2f} vs {paired.median_p_geometric:.2f} ({objects})"
            record["refinement errors"] = len(errored)
            record[f"median simulated {unit} used"] = _median([r.trials_used for r in mine])
            record["robust success: median p of refined vs best geometric grasps (objects checked)"] = robust
            for engine in engines:
                held = TransferRate.of([r for r in self.transfer if r.refiner == refiner and r.engine == engine])
                record[f"transfer to {engine}: verified refined grasps holding / verified [95 % CI]"] = rate(
                    held.held, held.verified
                )
            if not engines:
                record["transfer to another model"] = "not checked"
            records.append(record)
        return Table.of(records)

    def comparison_table(self) -> Table:
        """Refiners at equal budget; trials to the first success are counted for verified refinements only and
        the others (censored at the budget) are counted beside them."""
        budget, unit = self.config.budget, self.config.make_objective().budget_unit
        records = []
        for refiner in self.refiners:
            mine, errored = self.of(refiner), self.errors_of(refiner)
            total = len(mine) + len(errored)
            first = [
                r.trials_to_first_success for r in mine if r.verified_success and r.trials_to_first_success is not None
            ]
            records.append(
                {
                    "refiner": refiner,
                    "refined objects": total,
                    "verified success / refined": f"{sum(r.verified_success for r in mine)}/{total}",
                    "solved by the stop rule / refined": f"{sum(r.solved for r in mine)}/{total}",
                    f"median {unit} to first success (verified refinements)": _median(first),
                    "verified with a first success / refined": f"{len(first)}/{total}",
                    f"censored: no verified first success within the budget of {budget} {unit} / refined": (
                        f"{total - len(first)}/{total}"
                    ),
                    f"median {unit} used (all refinements)": _median([r.trials_used for r in mine]),
                    "median wall (s)": _median([r.wall_s for r in mine]),
                    "total wall (s)": sum(r.wall_s for r in mine) if mine else None,
                }
            )
        return Table.of(records)

    @property
    def objective(self) -> str:
        """The run's objective (``paper`` or ``robust``)."""
        return self.config.objective

    @property
    def refined_objects(self) -> list[str]:
        """Objects given to some refiner (refined or errored), sorted."""
        return sorted({r.object for r in self.refinements} | {e.object for e in self.refinement_errors})

    def robustness_table(self) -> Table:
        """Robust success of each refined object's start, best geometric and refined grasps: one row per object,
        one column per grasp kind, each cell successes / perturbed executions = p [95 % Wilson interval]."""
        checked = {(r.object, r.grasp): r for r in self.robustness}
        kinds: list[tuple[str, str | None]] = [(START, None), (GEOMETRIC, None)]
        kinds += [(refined_kind(refiner), refiner) for refiner in self.refiners]
        errored = {(e.object, e.refiner) for e in self.refinement_errors}
        refined = {(r.object, r.refiner) for r in self.refinements}
        rows = []
        for name in self.refined_objects:
            row: list[Any] = [name]
            for kind, refiner in kinds:
                found = checked.get((name, kind))
                if found is not None:
                    row.append(rate(found.successes, found.samples))
                elif (name, refiner) in errored:
                    row.append("refiner raised: no grasp")
                elif refiner is not None and (name, refiner) not in refined:
                    row.append("not refined")
                else:
                    row.append("not checked")
            rows.append(row)
        headers = ["object"] + [
            f"{label}: successes / perturbed executions = p [95 % CI]"
            for label in ["start (failed candidate)", "best geometric candidate", *self.refiners]
        ]
        return Table(headers, rows)

    def robustness_summary_table(self) -> Table:
        """Per refiner: the median robust success of its refined grasps against the best geometric candidates
        of the same objects, with how many objects that is and how many are missing and why."""
        records = []
        for refiner in self.refiners:
            mine = self.of(refiner)
            refined = len(mine) + len(self.errors_of(refiner))
            paired = refiner_robustness(self.robustness, refiner)
            checked = {r.object for r in self.robustness if r.grasp == refined_kind(refiner)}
            records.append(
                {
                    "refiner": refiner,
                    "refined objects": refined,
                    "checked: objects with refined and geometric robust success / refined objects": (
                        f"{paired.objects}/{refined}"
                    ),
                    "refiner raised (no refined grasp)": len(self.errors_of(refiner)),
                    "refined grasps not checked": sum(r.object not in checked for r in mine),
                    "median robust success p, refined grasps (checked objects)": paired.median_p_refined,
                    "median robust success p, best geometric candidates (same objects)": paired.median_p_geometric,
                    "objects: refined higher / equal / lower p than geometric": (
                        f"{paired.refined_better}/{paired.tied}/{paired.refined_worse}"
                    ),
                }
            )
        return Table.of(records)

    def transfer_table(self) -> Table:
        """Per refiner and model: the transfer rate of the refined grasps verified in MuJoCo (verified ones that
        hold in the other model / verified ones), the unverified ones, the starts, and the objects missing."""
        records = []
        for engine in sorted({r.engine for r in self.transfer}):
            for refiner in self.refiners:
                mine = [r for r in self.transfer if r.refiner == refiner and r.engine == engine]
                checked = {r.object for r in mine}
                transfer = TransferRate.of(mine)
                records.append(
                    {
                        "refiner": refiner,
                        "checked in": engine,
                        "transfer rate: verified refined grasps holding (all trials) / verified in MuJoCo [95 % CI]": (
                            rate(transfer.held, transfer.verified)
                        ),
                        "unverified refined grasps holding / unverified": (
                            f"{transfer.unverified_held}/{transfer.unverified}"
                        ),
                        "failed starts still failing / starts": f"{transfer.starts_failing}/{transfer.starts}",
                        "refined objects not checked": sum(r.object not in checked for r in self.of(refiner)),
                        "refiner raised (no refined grasp)": len(self.errors_of(refiner)),
                    }
                )
        return Table.of(records)

    def error_table(self) -> Table:
        """Every object that failed, and every refiner that raised on an object, with the reason."""
        rows = [[o.name, "(object)", o.reason] for o in self.objects if o.object_class is ObjectClass.ERROR]
        rows += [[e.object, e.refiner, e.error] for e in self.refinement_errors]
        return Table(["object", "refiner", "reason"], rows)

    def stage_table(self) -> Table:
        """Total time per stage, summed over objects (CPU-side wall time of the workers); the objective's own
        judging of the candidates says so where no object recorded it."""
        stages = [
            ("setup (load, settle, render)", "seconds_setup"),
            ("label", "seconds_label"),
            ("candidate trials", "seconds_trials"),
            ("the objective's judging of the candidates (robust: their estimates)", "seconds_judge"),
            ("refinement + verification", "seconds_refine"),
        ]

        def total(key: str) -> float:
            return sum(getattr(o, key) or 0.0 for o in self.objects)

        rows = [[name, self._judging_seconds() if key == "seconds_judge" else total(key)] for name, key in stages]
        return Table(["stage", "seconds (summed over objects)"], rows)

    def _judging_seconds(self) -> Any:
        """The stage table's cell of the objective's judging: its total over the objects, seconds; where no
        object recorded it, why; in a run resumed across schema version 6, how many objects it leaves out."""
        recorded = [o.seconds_judge for o in self.objects if o.seconds_judge is not None]
        if not recorded:
            if self.config.make_objective().candidate_judging is None:
                return f"none: the {self.objective} objective judges by the trials alone"
            return "not recorded: a run older than schema version 6"
        missing = sum(o.seconds_judge is None and o.seconds_trials is not None for o in self.objects)
        if not missing:
            return sum(recorded)
        objects = f"{missing} object{'s' * (missing != 1)}"
        return f"{cell(sum(recorded))} ({objects} from before schema version 6 not timed)"

    def to_dict(self) -> dict[str, Any]:
        """The report's tables as ``{name: [{header: cell text}]}`` (keys: objects, rescued, refiners,
        robustness, robustness_refiners, transfer, errors, stages)."""
        tables = {
            "objects": self.objects_table(),
            "rescued": self.rescue_table(),
            "refiners": self.comparison_table(),
            "robustness": self.robustness_table(),
            "robustness_refiners": self.robustness_summary_table(),
            "transfer": self.transfer_table(),
            "errors": self.error_table(),
            "stages": self.stage_table(),
        }
        return {
            name: [dict(zip(t.headers, (cell(v) for v in row), strict=True)) for row in t.rows]
            for name, t in tables.items()
        }


def runs_table(runs: Sequence[tuple[str, RunSummary]]) -> Table:
    """Several runs side by side (e.g. one per objective): per run and refiner, the verified success, the median
    robust success of the refined grasps against the best geometric candidates of the same objects, and the
    transfer rate per model, each with its denominator."""
    records = []
    for label, summary in runs:
        engines = sorted({r.engine for r in summary.transfer})
        for refiner in summary.refiners:
            total = len(summary.of(refiner)) + len(summary.errors_of(refiner))
            paired = refiner_robustness(summary.robustness, refiner)
            rates = []
            for engine in engines:
                held = TransferRate.of([r for r in summary.transfer if r.refiner == refiner and r.engine == engine])
                rates.append(f"{engine}: {rate(held.held, held.verified)}")
            records.append(
                {
                    "run": label,
                    "objective": summary.objective,
                    "refiner": refiner,
                    "verified success / refined objects": (
                        f"{sum(r.verified_success for r in summary.of(refiner))}/{total}"
                    ),
                    "objects with refined and geometric robust success / refined objects": f"{paired.objects}/{total}",
                    "median robust success p, refined grasps": (
                        paired.median_p_refined if paired.objects else "not checked"
                    ),
                    "median robust success p, best geometric candidates (same objects)": (
                        paired.median_p_geometric if paired.objects else "not checked"
                    ),
                    "transfer rate per model: verified refined grasps holding / verified in MuJoCo [95 % CI]": (
                        "; ".join(rates) or "not checked"
                    ),
                }
            )
    return Table.of(records)


def _median(values: Sequence[float]) -> float | None:
    return float(statistics.median(values)) if values else None
