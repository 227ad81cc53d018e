"""What a cheaper realistic trial would save, and how many outcomes it would change.

    python benchmarks/trial_cost.py --objects 12 --samples 20 --workers 2
    python benchmarks/trial_cost.py --first 12 --objects 48 --variants short-tugs   # a larger sample of one

Every labeller candidate of ``--objects`` urdfs objects from ``--first`` on in the ``realistic`` world meets the robust
objective's first ``--samples`` uncertainty samples under the realistic world as it is and under variants of
its trial that shorten it (each a world registered for this process only, the settled object and the
candidates those of the realistic world):

- ``no-cruise``: the carry after the hold only as long as it takes to reach the cruise speed and
  stop again (speed² / acceleration ≈ 0.052 m instead of 0.3 m): the same accelerations, so the same loads on
  the grip, without the second at constant speed;
- ``short-tugs``: the shake's five tugs pull 0.2 s each instead of 0.5 s (the same forces);
- ``short-hold``: half the hold after the lift;
- ``all``: the three together.

``--variants`` picks some of them (default: all four), always beside the realistic trial.

The variants of one object run back to back on the same threads, each first in turn from object to object.
Reported per variant: seconds per sample over all its trials and the ratio of its total to the realistic
trial's (what a run's CPU scales with), the sample outcomes that differ from the realistic trial's (the same
perturbations: failing now where it held, holding now where it failed), the grasps whose verdict changes
(robust success: p̂ ≥ 0.9 over the samples), and the phase each failed trial lost the object in
(``lost_in``; none: held but failed, e.g. turned).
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
VARIANTS: dict[str, tuple[str, dict, dict]] = {
    "realistic": ("realistic (0.3 m transport, tugs 0.5 s, hold 0.5 s)", {}, {}),
    "no-cruise": ("transport, no cruise", SHORT_CARRY, {}),
    "short-tugs": ("tugs 0.2 s", SHORT_TUGS, {}),
    "short-hold": ("hold 0.25 s", {}, {"hold_time": 0.25}),
    "all": ("all three", SHORT_CARRY | SHORT_TUGS, {"hold_time": 0.25}),
}
"""Variant key → (what it is, World fields, TrialConfig fields replaced in the realistic world)."""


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
    parser.add_argument("--objects", type=int, default=12, help="urdfs objects, from --first on")
    parser.add_argument("--first", type=int, default=0, help="the first urdfs object")
    parser.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS)[1:], default=list(VARIANTS)[1:], help="beside the realistic"
    )
    parser.add_argument("--samples", type=int, default=20, help="uncertainty samples per grasp")
    parser.add_argument("--workers", type=int, default=2, help="simulator threads")
    args = parser.parse_args()
    model, target = RobustConfig().uncertainty, RobustConfig().target_p
    names = ["realistic", *args.variants]
    configs = {name: variant_config(i, *VARIANTS[name][1:]) for i, name in enumerate(names)}
    perturbations = [Perturbation.draw_robust(model, 0, i) for i in range(args.samples)]
    seconds: dict[str, float] = collections.defaultdict(float)  # summed over objects
    results: dict[str, list] = collections.defaultdict(list)  # every trial, grasp-major, sample-minor
    started = time.perf_counter()
    for number in range(args.first, args.first + args.objects):
        spec = f"urdfs:{number}"
        reference = make_engine(spec, configs[names[0]])  # labels the object, then runs the realistic trials
        candidates = [] if reference.exceeds_gripper else label_simulator_image(reference, seed=0).candidates
        if not candidates:
            reference.close()
            continue
        trials = [(reference.to_world(c.rect), p) for c in candidates for p in perturbations]
        order = names[number % len(names) :] + names[: number % len(names)]  # each variant first in turn
        for name in order:
            engine = reference if name == names[0] else make_engine(spec, configs[name])
            began = time.perf_counter()
            results[name] += engine.execute_batch(trials, args.workers)
            seconds[name] += time.perf_counter() - began
            engine.close()
        print(f"{spec}: {len(candidates)} grasp{'s' * (len(candidates) != 1)}", flush=True)
    base = results[names[0]]
    if not base:
        raise SystemExit("no grasps: no object had a candidate")
    grasps = len(base) // args.samples
    print(f"\n{grasps} grasps, {args.samples} samples each ({len(base)} trials per variant), ", end="")
    print(f"{time.perf_counter() - started:.0f} s in all\n")
    print(
        "| trial | seconds per sample (all trials) | against the realistic trial (ratio of the totals) | sample "
        "outcomes that differ: failing now / holding now | grasps whose verdict differs (p̂ ≥ 0.9) | mean abs. Δp̂ | "
        "failures lost in (lift, hold, transport, shake; held but failed) |"
    )
    print("|---|---|---|---|---|---|---|")
    p0 = per_grasp_p(base, args.samples)
    for name in names:
        now_failing = sum(a.success and not b.success for a, b in zip(base, results[name], strict=True))
        now_holding = sum(b.success and not a.success for a, b in zip(base, results[name], strict=True))
        p = per_grasp_p(results[name], args.samples)
        verdicts = sum((a >= target) != (b >= target) for a, b in zip(p0, p, strict=True))
        delta = statistics.fmean(abs(a - b) for a, b in zip(p0, p, strict=True))
        lost = collections.Counter(str(r.lost_in) for r in results[name] if not r.success)
        phases = ", ".join(str(lost[phase]) for phase in ("lift", "hold", "transport", "shake", "None"))
        print(
            f"| {VARIANTS[name][0]} | {seconds[name] / len(base):.4f} | {seconds[name] / seconds[names[0]]:.2f} | "
            f"{now_failing} / {now_holding} of {len(base)} | {verdicts}/{grasps} | {delta:.3f} | {phases} |"
        )


def per_grasp_p(results: list, samples: int) -> list[float]:
    """The success rate of each grasp's ``samples`` consecutive trials."""
    return [sum(r.success for r in results[i : i + samples]) / samples for i in range(0, len(results), samples)]


if __name__ == "__main__":
    main()
