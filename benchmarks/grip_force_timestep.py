"""Grip force against the physics timestep and the fingers' drive inertia: does more squeeze drop more objects?

Every labeller candidate of urdfs 0 … N-1 (paper world, the paper's 3 seeded trials, one thread) is tried at
each grip force, timestep and finger drive inertia (the paper world's physics with that much joint armature on
each finger: the realistic world's ``finger_drive_inertia``); a force sweep that physics would leave flat (urdfs
0–24 weigh 0.1 kg each: every force holds them) shows where the simulation, not the grasp, decides.

    .venv/bin/python benchmarks/grip_force_timestep.py --objects 25
    .venv/bin/python benchmarks/grip_force_timestep.py --objects 25 --forces 20 40 --drive-inertias 0 0.05 0.1 0.2
    .venv/bin/python benchmarks/grip_force_timestep.py --objects 25 --gripper robotiq-2f85 --forces 20 100 235 \
        --drive-inertias 0 0.05 0.2
    .venv/bin/python benchmarks/grip_force_timestep.py --objects 25 --forces 20 40 --drive-inertias 0 0.2 \
        --timesteps 0.002 --closing-speed 0.127
"""

from __future__ import annotations

import argparse
import dataclasses

from candidate_sweep import candidate_sweep

from grasprefine.grippers import GRIPPERS
from grasprefine.sim import PhysicsConfig, SimConfig
from grasprefine.sim.worlds import WORLDS


def world_with_drive(inertia: float) -> str:
    """The name of the paper world with ``inertia`` kg of drive inertia per finger, registered if new."""
    if inertia == 0:
        return "paper"
    name = f"paper+drive{inertia:g}"
    WORLDS.setdefault(name, dataclasses.replace(WORLDS["paper"], name=name, finger_drive_inertia=inertia))
    return name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=25, help="urdfs objects 0 … N-1")
    parser.add_argument("--forces", type=float, nargs="+", default=[10.0, 20.0, 30.0, 40.0], help="newtons")
    parser.add_argument("--timesteps", type=float, nargs="+", default=[0.002, 0.001], help="seconds")
    parser.add_argument("--drive-inertias", type=float, nargs="+", default=[0.0], help="kilograms per finger")
    parser.add_argument("--gripper", default="rg2", choices=sorted(GRIPPERS))
    parser.add_argument("--closing-speed", type=float, default=None, help="m/s (default: the gripper's)")
    args = parser.parse_args()
    hand = GRIPPERS[args.gripper].config
    if args.closing_speed is not None:
        hand = dataclasses.replace(hand, closing_speed=args.closing_speed)
    settings = {
        (inertia, step, force): SimConfig(
            gripper=dataclasses.replace(hand, grip_force=force),
            physics=PhysicsConfig(timestep=step),
            world=world_with_drive(inertia),
        )
        for inertia in args.drive_inertias
        for step in args.timesteps
        for force in args.forces
    }
    succeeded = dict.fromkeys(settings, 0)
    seconds = dict.fromkeys(settings, 0.0)
    candidates = 0
    reference = SimConfig(gripper=GRIPPERS[args.gripper].config)
    for swept in candidate_sweep(args.objects, reference, settings):
        candidates += len(swept.rects)
        for key, results in swept.results.items():
            seconds[key] += swept.seconds[key]
            succeeded[key] += sum(r.success for r in results)
    print(
        f"{args.gripper} closing at {hand.closing_speed:g} m/s: {candidates} candidates (the default settings' "
        "labeller candidates), 3 trials each"
    )
    print("| drive inertia | timestep | " + " | ".join(f"{force:g} N" for force in args.forces) + " | trial time |")
    print("|---|---|" + "---|" * (len(args.forces) + 1))
    for inertia in args.drive_inertias:
        for step in args.timesteps:
            cells = [f"{succeeded[inertia, step, force]}/{candidates}" for force in args.forces]
            total = sum(seconds[inertia, step, force] for force in args.forces)
            print(f"| {inertia:g} kg | {step * 1000:g} ms | " + " | ".join(cells) + f" | {total:.0f} s |")


if __name__ == "__main__":
    main()
