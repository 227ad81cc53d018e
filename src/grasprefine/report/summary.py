"""The numbers of a run's report, computed from its results database alone."""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grasprefine.stats import wilson_interval
from grasprefine.store import ResultStore


@dataclass(frozen=True)
class Table:
    """A table for the report, rendered to Markdown and HTML alike."""

    headers: list[str]
    rows: list[list[Any]]

    def markdown(self) -> str:
        """GitHub-flavoured Markdown."""
        lines = ["| " + " | ".join(self.headers) + " |", "|" + "---|" * len(self.headers)]
        lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in self.rows]
        return "\n".join(lines)

    def html(self) -> str:
        """An HTML table (cells escaped)."""
        from html import escape

        head = "".join(f"<th>{escape(h)}</th>" for h in self.headers)
        body = "".join("<tr>" + "".join(f"<td>{escape(_cell(v))}</td>" for v in row) + "</tr>" for row in self.rows)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:,.0f}"
    return str(value).replace("|", "\\|")


@dataclass(frozen=True)
class RunSummary:
    """What the report says about a run."""

    objects: list[dict[str, Any]]
    refinements: list[dict[str, Any]]
    refiners: list[str]
    config: dict[str, Any]
    robustness: list[dict[str, Any]]
    transfer: list[dict[str, Any]]

    @staticmethod
    def load(store: ResultStore) -> RunSummary:
        """Read a run's summary from its database."""
        refinements = store.rows("refinements")
        for row in refinements:
            row["episode_rewards"] = json.loads(row["episode_rewards"])
        config = json.loads(store.meta("config") or "{}")
        refiners = list(config.get("refiners", sorted({r["refiner"] for r in refinements})))
        return RunSummary(
            store.rows("objects"), refinements, refiners, config, store.rows("robustness"), store.rows("transfer")
        )

    def of(self, refiner: str) -> list[dict[str, Any]]:
        """The refinements made by ``refiner``."""
        return [r for r in self.refinements if r["refiner"] == refiner]

    @staticmethod
    def read(path: Path) -> RunSummary:
        """:meth:`load` from the database file at ``path``."""
        store = ResultStore(path)
        try:
            return RunSummary.load(store)
        finally:
            store.close()

    def count(self, object_class: str) -> int:
        """Objects of one class."""
        return sum(o["class"] == object_class for o in self.objects)

    def paper_table(self) -> Table:
        """The paper-style summary: one row per refiner."""
        total = len(self.objects)
        excluded = self.count("excluded_too_wide")
        rows = []
        for refiner in self.refiners:
            mine = self.of(refiner)
            refined = sum(r["verified_success"] for r in mine)
            low, high = wilson_interval(refined, len(mine))
            rate = f"{100 * refined / len(mine):.0f} % [{100 * low:.0f}, {100 * high:.0f}]" if mine else "–"
            rows.append(
                [
                    refiner,
                    total,
                    excluded,
                    self.count("error"),
                    self.count("graspable"),
                    self.count("ungraspable_geometry"),
                    self.count("no_candidates"),
                    f"{refined}/{len(mine)}",
                    rate,
                ]
            )
        headers = [
            "refiner",
            "objects",
            "excluded (too wide)",
            "errors",
            "graspable by geometry",
            "ungraspable by geometry",
            "no candidates",
            "refined to success (verified)",
            "success rate [95 % CI]",
        ]
        return Table(headers, rows)

    def comparison_table(self) -> Table:
        """Refiners at equal budget."""
        rows = []
        for refiner in self.refiners:
            mine = self.of(refiner)
            first = [r["trials_to_first_success"] for r in mine if r["trials_to_first_success"] is not None]
            rows.append(
                [
                    refiner,
                    f"{sum(r['verified_success'] for r in mine)}/{len(mine)}",
                    statistics.median(first) if first else None,
                    statistics.median(r["trials_used"] for r in mine) if mine else None,
                    statistics.median(r["wall_s"] for r in mine) if mine else None,
                    sum(r["wall_s"] for r in mine) if mine else None,
                ]
            )
        headers = [
            "refiner",
            "verified success",
            "median trials to first success",
            "median trials used",
            "median wall (s)",
            "total wall (s)",
        ]
        return Table(headers, rows)

    def robustness_table(self) -> Table:
        """Success probability under robustness perturbations, per grasp kind (pooled over objects) and object."""
        rows = []
        for grasp in sorted({r["grasp"] for r in self.robustness}):
            mine = [r for r in self.robustness if r["grasp"] == grasp]
            successes, samples = sum(r["successes"] for r in mine), sum(r["samples"] for r in mine)
            low, high = wilson_interval(successes, samples)
            rows.append(
                [
                    grasp,
                    "all objects",
                    f"{successes}/{samples}",
                    f"{100 * successes / samples:.0f} %",
                    f"[{100 * low:.0f}, {100 * high:.0f}]",
                ]
            )
        for r in self.robustness:
            rows.append(
                [
                    r["grasp"],
                    r["object"],
                    f"{r['successes']}/{r['samples']}",
                    f"{100 * r['probability']:.0f} %",
                    f"[{100 * r['low']:.0f}, {100 * r['high']:.0f}]",
                ]
            )
        return Table(["grasp", "object", "successes", "success probability", "95 % CI"], rows)

    def transfer_table(self) -> Table:
        """Agreement of another model (PyBullet, the UR5) with the floating gripper in MuJoCo, per refiner."""
        rows = []
        for refiner, engine in sorted({(r["refiner"], r["engine"]) for r in self.transfer}):
            mine = [r for r in self.transfer if r["refiner"] == refiner and r["engine"] == engine]
            refined = [r for r in mine if r["grasp"] == "best" and r["mujoco_success"]]
            starts = [r for r in mine if r["grasp"] == "start"]
            rows.append(
                [
                    refiner,
                    engine,
                    f"{sum(r['success'] for r in refined)}/{len(refined)}",
                    f"{sum(not r['success'] for r in starts)}/{len(starts)}",
                ]
            )
        headers = ["refiner", "checked in", "refined grasps still succeeding", "failed starts still failing"]
        return Table(headers, rows)

    def error_table(self) -> Table:
        """Every object that failed, with its reason."""
        rows = [[o["name"], o["reason"]] for o in self.objects if o["class"] == "error"]
        return Table(["object", "reason"], rows)

    def stage_table(self) -> Table:
        """Total time per stage, summed over objects (CPU-side wall time of the workers)."""
        stages = [
            ("setup (load, settle, render)", "seconds_setup"),
            ("label", "seconds_label"),
            ("candidate trials", "seconds_trials"),
            ("refinement + verification", "seconds_refine"),
        ]
        rows = [[name, sum(o[key] or 0.0 for o in self.objects)] for name, key in stages]
        return Table(["stage", "seconds (summed over objects)"], rows)
