"""An object's pivot in the hand against its sliding and torsional friction (the realistic world).

    python benchmarks/torsional_creep.py
    python benchmarks/torsional_creep.py --impratio 10     # the friction stiffness before the realistic world's
    python benchmarks/torsional_creep.py --object urdfs:11 --rect 319.452 290.519 -1.319 21.0 \\
        --frictions 0.5 1.0 --ratios 50 100 200

A grasp off the object's centre of mass leaves the object's weight as a torque about the closing axis, the
pads' contact normal, which only the contacts' torsional friction resists. MuJoCo's elliptic friction cone
regularises its rows so that ``R_j μ_j² = R_1 μ_1²``: the torsional row's softness grows as the square of
the ratio of sliding to torsional friction, and a soft row creeps under a steady torque. At ``impratio`` 10 the
outcome follows that ratio, not the torsional limit; at the realistic world's 100 it follows the torsional
coefficient, as Coulomb friction says (``docs/benchmarks.md``). For each sliding μ
(the object's material overridden) and each ratio μ / μ_torsional (the object's geoms' torsional coefficient
set to μ / ratio, metres), the grasp's seeded trials are run and their outcome, the phase that lost the object
and its final rotation are printed as a Markdown table. The default grasp (urdfs:11, near one end of the
object) is the one behind the sensitivity study's non-monotone friction row (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from grasprefine.sim import GraspSimulator, PhysicsConfig, SimConfig
from grasprefine.types import GraspRect

OVERRIDE_SOURCE = "torsional creep benchmark override"
"""The material source named on an overridden friction."""


def pivots(
    obj: str, rect: GraspRect, friction: float, ratio: float, trials: int, seed: int, impratio: float | None
) -> list[str]:
    """``outcome/phase lost in/rotation°`` of each seeded trial of ``rect`` with the object's sliding friction
    ``friction`` and torsional coefficient ``friction / ratio``, at ``impratio`` (None: the world's)."""
    config = SimConfig(world="realistic", physics=PhysicsConfig(impratio=impratio))
    base = GraspSimulator(obj, config)
    material = dataclasses.replace(base.object.material, friction=friction, friction_source=OVERRIDE_SOURCE)
    sim = GraspSimulator(dataclasses.replace(base.object, material=material), config)
    sim.model.geom_friction[sim.ids.object_geoms, 1] = friction / ratio
    result = sim.evaluate(rect, trials=trials, seed=seed)
    return [f"{t.outcome.value}/{t.lost_in or '–'}/{t.rotation_deg:.0f}°" for t in result.trials]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--object", default="urdfs:11")
    parser.add_argument("--rect", type=float, nargs=4, default=(319.452, 290.519, -1.319, 21.0), help="X Y THETA W")
    parser.add_argument("--frictions", type=float, nargs="+", default=(0.5, 1.0), help="sliding μ")
    parser.add_argument("--ratios", type=float, nargs="+", default=(50.0, 100.0, 200.0), help="μ / μ_torsional")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--impratio", type=float, default=None, help="MuJoCo impratio (default: the world's)")
    args = parser.parse_args()
    rect = GraspRect(*args.rect)
    started = time.perf_counter()
    impratio = SimConfig(world="realistic", physics=PhysicsConfig(impratio=args.impratio)).impratio
    print(
        f"{args.object} rect {rect.as_tuple()}, realistic world, impratio {impratio:g}, "
        f"{args.trials} trials, seed {args.seed}\n"
    )
    print("| sliding μ | μ / μ_torsional | torsional μ (m) | trials: outcome/lost in/rotation |")
    print("|---|---|---|---|")
    for friction in args.frictions:
        for ratio in args.ratios:
            outcomes = pivots(args.object, rect, friction, ratio, args.trials, args.seed, args.impratio)
            print(f"| {friction:g} | {ratio:g} | {friction / ratio:.4f} | {', '.join(outcomes)} |")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
