"""``grasprefine transfer RUN_DIR [--to pybullet|ur5|mujoco]``: re-run a run's refined grasps and failed starts in
another model: the PyBullet engine, MuJoCo with the gripper on a UR5 arm, or MuJoCo itself for a run made in
another engine (:data:`TARGETS`, built from the engine and robot registries).

For every refinement, the failed start grasp and the refined grasp are each executed with the run's N trials
(the same seeded perturbations) in the other model. Each grasp is mapped to the world by
:func:`grasprefine.sim.mapping.image_to_world` from the object's stored overhead view
(:mod:`grasprefine.fidelity.views`): PyBullet trials need no MuJoCo scene once the view is stored. A grasp
*holds* in the other model when all its trials succeed there; it *agrees* with MuJoCo when it holds there
exactly when it held in MuJoCo (refined grasps: the MuJoCo verification; starts: failed candidates). The
transfer rate of a refiner is its verified refined grasps that hold / its verified refined grasps. Rows
(:class:`~grasprefine.store.TransferRow`, ``grasp`` :data:`~grasprefine.store.START` or
:data:`~grasprefine.store.REFINED`) go to the run's ``transfer`` table and into the report.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grasprefine.fidelity.views import ObjectView, run_views
from grasprefine.pipeline import RunConfig, open_run
from grasprefine.robots import ROBOTS
from grasprefine.sim import ENGINES, Engine, Perturbation, make_engine
from grasprefine.sim.config import SimConfig
from grasprefine.stats import wilson_interval
from grasprefine.store import REFINED, START, RefinementRow, TransferRow, refined_kind
from grasprefine.types import TrialResult, WorldGrasp

TARGETS: dict[str, str] = {
    **{name: f"the {entry.description} engine" for name, entry in ENGINES.items() if name != "mujoco"},
    **{name: f"MuJoCo with the gripper on the {name} arm" for name in ROBOTS if name != "floating"},
    "mujoco": "MuJoCo with the floating gripper (for a run made in another engine)",
}
"""The models a run's grasps can be transferred to, by name: every engine of :data:`~grasprefine.sim.ENGINES`
with the floating gripper, and MuJoCo with every arm of :data:`~grasprefine.robots.ROBOTS` (the first is the
default)."""


@dataclass(frozen=True)
class TransferCheck:
    """What one ``transfer`` did.

    Attributes:
        engine: the target model (a key of :data:`TARGETS`).
        objective: the name of the run's objective.
        rows: one row per refinement and grasp (``start``, ``refined``), in object and refiner order.
        views: the object views the grasps were mapped with, by object.
        rendered: objects whose view was rendered (and stored) by this check rather than read from the run.
    """

    engine: str
    objective: str
    rows: tuple[TransferRow, ...]
    views: dict[str, ObjectView]
    rendered: tuple[str, ...]


def run_transfer(run_dir: Path, target: str = "pybullet") -> TransferCheck:
    """Check every refinement of the run in ``run_dir`` in ``target``; rows are stored and returned."""
    if target not in TARGETS:
        raise ValueError(f"transfer target must be one of {', '.join(TARGETS)}, got {target!r}")
    with open_run(run_dir) as run:
        config = run.config
        refinements = run.store.read(RefinementRow)
        names = sorted({r.object for r in refinements})
        views, rendered = run_views(run, names)
        rows = []
        for name in names:
            with closing(target_engine(name, target, config.sim)) as other:
                rows += _object_rows(other, target, views[name], [r for r in refinements if r.object == name], config)
        run.store.put(rows)
    return TransferCheck(target, config.objective, tuple(rows), views, rendered)


def _object_rows(
    engine: Engine, target: str, view: ObjectView, refinements: Sequence[RefinementRow], config: RunConfig
) -> list[TransferRow]:
    """The start and the refined grasp of each of one object's ``refinements``, mapped from the run's view of
    the object and tried with the run's seeded trials in ``engine`` (the object in ``target``)."""
    tried: dict[tuple[float, ...], list[TrialResult]] = {}  # every refiner of an object starts alike
    rows = []
    for refinement in refinements:
        for grasp, rect, mujoco_success in (
            (START, refinement.start, False),
            (REFINED, refinement.best, refinement.verified_success),
        ):
            if rect.as_tuple() not in tried:
                tried[rect.as_tuple()] = seeded_trials(
                    engine, view.to_world(rect, config.sim), config.seed, config.trials
                )
            results = tried[rect.as_tuple()]
            rows.append(
                TransferRow(
                    object=refinement.object,
                    refiner=refinement.refiner,
                    grasp=grasp,
                    engine=target,
                    mujoco_success=mujoco_success,
                    successes=sum(r.success for r in results),
                    samples=len(results),
                    holds=all(r.success for r in results),
                    outcomes=tuple(str(r.outcome) for r in results),
                )
            )
    return rows


def target_settings(target: str, config: SimConfig) -> SimConfig:
    """The run's simulator settings moved to ``target``: an engine with the floating gripper, or MuJoCo with
    the gripper on the robot of that name."""
    if target not in TARGETS:
        raise ValueError(f"transfer target must be one of {', '.join(TARGETS)}, got {target!r}")
    if target in ENGINES:
        return dataclasses.replace(config, engine=target, robot="floating")
    return dataclasses.replace(config, engine="mujoco", robot=target)


def target_engine(name: str, target: str, config: SimConfig) -> Engine:
    """Object ``name`` in ``target`` (:func:`target_settings`; the object loaded as the run's simulator loads it,
    settled by the target's engine)."""
    return make_engine(name, target_settings(target, config))


def seeded_trials(engine: Engine, world: WorldGrasp, seed: int, trials: int) -> list[TrialResult]:
    """``trials`` trials of ``world`` in ``engine``, trial ``i`` under the perturbation drawn from ``(seed, i)``
    with the engine's trial settings: a run's N trials, mapped from another model's view."""
    return [engine.execute(world, Perturbation.draw(engine.config.trial, seed, i)) for i in range(trials)]


def kind_of(row: TransferRow) -> str:
    """The grasp kind of a transfer row: ``start`` or ``refined:REFINER``."""
    return START if row.grasp == START else refined_kind(row.refiner)


def records(rows: Sequence[TransferRow]) -> list[dict[str, Any]]:
    """One JSON record per grasp and engine (a start shared by several refiners once): ``object``, ``kind``,
    ``engine``, ``samples`` (trials in the other model), ``successes``, ``holds`` (all trials succeeded),
    ``mujoco_success`` (refined: verified in MuJoCo; start: false, a failed candidate), ``agrees``
    (``holds == mujoco_success``) and ``outcomes``."""
    seen: set[tuple[str, str, str]] = set()
    out = []
    for row in rows:
        key = (row.object, kind_of(row), row.engine)
        if key in seen:
            continue
        seen.add(key)
        out.append(
            {
                "object": row.object,
                "kind": key[1],
                "engine": row.engine,
                "samples": row.samples,
                "successes": row.successes,
                "holds": row.holds,
                "mujoco_success": row.mujoco_success,
                "agrees": row.holds == row.mujoco_success,
                "outcomes": list(row.outcomes),
            }
        )
    return out


@dataclass(frozen=True)
class TransferRate:
    """How one refiner's refined grasps (or a pool of refiners') fare in another model.

    Attributes:
        verified: refined grasps verified in MuJoCo (the denominator of the rate).
        held: of those, the grasps that hold in the other model (all trials succeed).
        unverified: refined grasps not verified in MuJoCo (outside the rate).
        unverified_held: of those, the grasps that hold in the other model.
        starts: the start grasps checked (failed candidates).
        starts_failing: of those, the starts that do not hold in the other model either.
    """

    verified: int
    held: int
    unverified: int
    unverified_held: int
    starts: int
    starts_failing: int

    @property
    def rate(self) -> float | None:
        """``held / verified``, None without verified grasps."""
        return self.held / self.verified if self.verified else None

    @property
    def ci(self) -> tuple[float, float]:
        """95 % Wilson interval of :attr:`rate` ((0, 0) without verified grasps)."""
        return wilson_interval(self.held, self.verified)

    def to_dict(self) -> dict[str, Any]:
        """The counts, ``rate`` and ``ci``."""
        return dataclasses.asdict(self) | {"rate": self.rate, "ci": list(self.ci)}

    @staticmethod
    def of(rows: Sequence[TransferRow]) -> TransferRate:
        """The rate of transfer rows (of one engine; one refiner, or pooled: a start counts once per object)."""
        refined = [r for r in rows if r.grasp == REFINED]
        starts = {r.object: r for r in rows if r.grasp == START}.values()
        verified = [r for r in refined if r.mujoco_success]
        unverified = [r for r in refined if not r.mujoco_success]
        return TransferRate(
            verified=len(verified),
            held=sum(r.holds for r in verified),
            unverified=len(unverified),
            unverified_held=sum(r.holds for r in unverified),
            starts=len(starts),
            starts_failing=sum(not r.holds for r in starts),
        )


def summary(check: TransferCheck, refiners: Sequence[str]) -> dict[str, Any]:
    """The JSON summary: ``objective``, ``engine``, ``objects``, ``pooled`` and ``refiners`` (per refiner) as
    :meth:`TransferRate.to_dict`, and ``views`` (``rendered``: objects whose view this check rendered;
    ``differing_from_run_image``: objects whose rendered RGB image differs from the run's stored one)."""
    rows = check.rows
    return {
        "objective": check.objective,
        "engine": check.engine,
        "objects": len({r.object for r in rows}),
        "pooled": TransferRate.of(rows).to_dict(),
        "refiners": {name: TransferRate.of([r for r in rows if r.refiner == name]).to_dict() for name in refiners},
        "views": {
            "rendered": len(check.rendered),
            "differing_from_run_image": sorted(n for n, v in check.views.items() if not v.matches_run_image),
        },
    }
