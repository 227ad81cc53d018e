"""The friction rows' stiffness (MuJoCo's ``impratio``) against what the realistic world's trials report.

MuJoCo's friction is a soft constraint: below the Coulomb limit a held object still creeps at a rate that
falls as ``impratio`` (the ratio of the normal to the frictional rows' regularisation) rises. The elliptic
cone sets the torsional row's regularisation to the sliding rows' times (sliding / torsional friction)² (m⁻²),
so at a given fraction of its limit an object's pivot about the pads' contact normal creeps as μ² / μ_torsional
over impratio, and a grasp off the centre of mass turns in the hand under torques far below its torsional
limit (``benchmarks/torsional_creep.py``). A rubber pad on a rigid object shows micro-slip, not degrees of turn,
below the limit, so a physically honest setting is one at which the outcomes stop depending on it.

Every labeller candidate of urdfs 0 … N-1 (the realistic world, 3 seeded trials, one thread) is tried at each
``impratio`` (and timestep, and number of MuJoCo noslip iterations: a post-solve pass that removes slip
velocity, the alternative MuJoCo offers; 0 is off); per setting the table counts the trials by outcome, the
median in-hand rotation of the lifted ones and the time per trial.

    .venv/bin/python benchmarks/friction_impratio.py --objects 25
    .venv/bin/python benchmarks/friction_impratio.py --objects 25 --impratios 10 100 --timesteps 0.002 0.001
    .venv/bin/python benchmarks/friction_impratio.py --objects 25 --impratios 10 100 --noslip 0 10
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
from candidate_sweep import candidate_sweep

from grasprefine.sim import Engine, PhysicsConfig, SimConfig
from grasprefine.types import Outcome

WORLD = "realistic"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=25, help="urdfs objects 0 … N-1")
    parser.add_argument("--impratios", type=float, nargs="+", default=[10.0, 30.0, 100.0, 300.0, 1000.0])
    parser.add_argument("--timesteps", type=float, nargs="+", default=[0.002], help="seconds")
    parser.add_argument("--noslip", type=int, nargs="+", default=[0], help="MuJoCo noslip iterations (0: off)")
    args = parser.parse_args()
    settings = {
        (step, ratio, noslip): SimConfig(world=WORLD, physics=PhysicsConfig(timestep=step, impratio=ratio))
        for step in args.timesteps
        for ratio in args.impratios
        for noslip in args.noslip
    }
    outcomes: dict[tuple, collections.Counter] = {key: collections.Counter() for key in settings}
    rotations: dict[tuple, list[float]] = {key: [] for key in settings}
    seconds = dict.fromkeys(settings, 0.0)
    candidates = 0

    def set_noslip(key: tuple, engine: Engine) -> None:
        engine.model.opt.noslip_iterations = key[2]  # the trials' model (one thread: the main runner's)

    for swept in candidate_sweep(args.objects, SimConfig(world=WORLD), settings, set_noslip):
        candidates += len(swept.rects)
        for key, results in swept.results.items():
            seconds[key] += swept.seconds[key]
            for result in results:
                for trial in result.trials:
                    outcomes[key]["sim error" if trial.sim_error else trial.outcome] += 1
                    if trial.outcome in (Outcome.LIFTED_STABLE, Outcome.LIFTED_ROTATED):
                        rotations[key].append(trial.rotation_deg)
        print(f"{swept.spec}: {len(swept.rects)} candidates", flush=True)
    trials = 3 * candidates
    print(f"\n{WORLD} world: {candidates} candidates of urdfs 0–{args.objects - 1}, 3 seeded trials each ({trials})")
    print(
        "| timestep | impratio | noslip iterations | lifted stable | lifted rotated | dropped | not lifted | sim error "
        "| median rotation lifted | time per trial |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (step, ratio, noslip), counts in outcomes.items():
        lifted = rotations[step, ratio, noslip]
        print(
            f"| {step * 1000:g} ms | {ratio:g} | {noslip} | {counts[Outcome.LIFTED_STABLE]} "
            f"| {counts[Outcome.LIFTED_ROTATED]} | {counts[Outcome.DROPPED]} | {counts[Outcome.NO_LIFT]} "
            f"| {counts['sim error']} | {np.median(lifted) if lifted else float('nan'):.1f}° "
            f"| {seconds[step, ratio, noslip] / max(trials, 1) * 1000:.0f} ms |"
        )


if __name__ == "__main__":
    main()
