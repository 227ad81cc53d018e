"""What a cheaper realistic trial would save, and how many outcomes it would change.

    python benchmarks/trial_cost.py --objects 12 --samples 20 --workers 2

Every labeller candidate of the first ``--objects`` urdfs objects in the ``realistic`` world meets the robust
objective's first ``--samples`` uncertainty samples under the realistic world as it is and under variants of
its trial that shorten it (each a world registered for this process only, the settled object and the
candidates those of the realistic world):

- ``transport, no cruise``: the carry after the hold only as long as it takes to reach the cruise speed and
  stop again (speed² / acceleration ≈ 0.052 m instead of 0.3 m): the same accelerations, so the same loads on
  the grip, without the second at constant speed;
- ``tugs 0.2 s``: the shake's five tugs pull 0.2 s each instead of 0.5 s (the same forces);
- ``hold 0.25 s``: half the hold after the lift;
- ``all three``: the three together.

Reported per variant: seconds per sample (the variants of one object run back to back on the same threads),
the ratio to the realistic trial, how many sample outcomes differ from the realistic trial's (success or not,
the same perturbations), and how many grasps change verdict (robust success: p̂ ≥ 0.9 over the samples).
Where the realistic trial lost the object, the phase it lost it in is counted (``lost_in``).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import statistics
import time

from grasprefine.evaluation import label_simulator_image
from grasprefine.objectives.robust import RobustConfig
from grasprefine.sim import SimConfig, make_engine
from grasprefine.sim.carry import ShakeConfig, TransportConfig
from grasprefine.sim.config import TrialConfig
from grasprefine.sim.trial import Perturbation
from grasprefine.sim.worlds import WORLDS

REALISTIC = WORLDS["realistic"]
NO_CRUISE = TransportConfig().speed ** 2 / TransportConfig().acceleration
"""The carry's length that reaches the cruise speed and stops again at once, metres."""
SHORT_CARRY = {"transport": TransportConfig(distance=NO_CRUISE)}
SHORT_TUGS = {"shake": ShakeConfig(tug_time=0.2)}
VARIANTS: dict[str, tuple[dict, dict]] = {
    "realistic (0.3 m transport, tugs 0.5 s, hold 0.5 s)": ({}, {}),
    "transport, no cruise": (SHORT_CARRY, {}),
    "tugs 0.2 s": (SHORT_TUGS, {}),
    "hold 0.25 s": ({}, {"hold_time": 0.25}),
    "all three": (SHORT_CARRY | SHORT_TUGS, {"hold_time": 0.25}),
}
"""Variant name → (World fields, TrialConfig fields) replaced in the realistic world."""


def variant_config(number: int, world_fields: dict, trial_fields: dict) -> SimConfig:
    """The simulator settings of one variant, its world registered under a name of its own."""
    if not world_fields:
        world = "realistic"
    else:
        world = f"realistic-variant-{number}"
        WORLDS[world] = dataclasses.replace(REALISTIC, name=world, **world_fields)
    return SimConfig(world=world, trial=dataclasses.replace(TrialConfig(), **trial_fields))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", type=int, default=12, help="urdfs 0 … N-1")
    parser.add_argument("--samples", type=int, default=20, help="uncertainty samples per grasp")
    parser.add_argument("--workers", type=int, default=2, help="simulator threads")
    args = parser.parse_args()
    model, target = RobustConfig().uncertainty, RobustConfig().target_p
    configs = [variant_config(i, *fields) for i, fields in enumerate(VARIANTS.values())]
    perturbations = [Perturbation.draw_robust(model, 0, i) for i in range(args.samples)]
    seconds: dict[str, list[float]] = collections.defaultdict(list)  # per object, seconds per sample
    outcomes: dict[str, list[list[bool]]] = collections.defaultdict(list)  # per grasp, one per sample
    lost_in: collections.Counter[str] = collections.Counter()
    started = time.perf_counter()
    for number in range(args.objects):
        spec = f"urdfs:{number}"
        engines = [make_engine(spec, config) for config in configs]
        if engines[0].exceeds_gripper:
            continue
        candidates = label_simulator_image(engines[0], seed=0).candidates
        worlds = [engines[0].to_world(c.rect) for c in candidates]
        if not worlds:
            continue
        for name, engine in zip(VARIANTS, engines, strict=True):
            trials = [(world, p) for world in worlds for p in perturbations]
            began = time.perf_counter()
            results = engine.execute_batch(trials, args.workers)
            seconds[name].append((time.perf_counter() - began) / len(trials))
            outcomes[name] += [
                [r.success for r in results[i : i + args.samples]] for i in range(0, len(results), args.samples)
            ]
            if name == next(iter(VARIANTS)):
                lost_in.update(str(r.lost_in) for r in results if not r.success)
        for engine in engines:
            engine.close()
        print(f"{spec}: {len(worlds)} grasp{'s' * (len(worlds) != 1)}", flush=True)
    reference = next(iter(VARIANTS))
    base = outcomes[reference]
    if not base:
        raise SystemExit("no grasps: no object had a candidate")
    grasps, samples = len(base), sum(len(g) for g in base)
    print(
        f"\n{grasps} grasps of {len(seconds[reference])} objects, {args.samples} samples each ({samples} per variant)"
    )
    print(
        f"{time.perf_counter() - started:.0f} s in all; the realistic trial's failures lost the object in: "
        f"{dict(lost_in)}\n"
    )
    print(
        "| trial | seconds per sample (median over objects) | against the realistic trial | sample outcomes that "
        "differ | grasps whose verdict differs (p̂ ≥ 0.9) | mean abs. Δp̂ |"
    )
    print("|---|---|---|---|---|---|")
    for name in VARIANTS:
        differ = sum(
            a != b for grasp, other in zip(base, outcomes[name], strict=True) for a, b in zip(grasp, other, strict=True)
        )
        p = [sum(g) / len(g) for g in outcomes[name]]
        p0 = [sum(g) / len(g) for g in base]
        verdicts = sum((a >= target) != (b >= target) for a, b in zip(p0, p, strict=True))
        delta = statistics.fmean(abs(a - b) for a, b in zip(p0, p, strict=True))
        mid = statistics.median(seconds[name])
        ratios = [s / r for s, r in zip(seconds[name], seconds[reference], strict=True)]
        print(
            f"| {name} | {mid:.4f} | {statistics.median(ratios):.2f} | {differ}/{samples} | {verdicts}/{grasps} | "
            f"{delta:.3f} |"
        )


if __name__ == "__main__":
    main()
