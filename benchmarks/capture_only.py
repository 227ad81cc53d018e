"""Captures judged on the true object: how good are the grasps `grasprefine plan` finds from a depth image alone?

    python benchmarks/capture_only.py --urdfs 800:810 --out out/capture-only
    python benchmarks/capture_only.py --urdfs 800:820 --kit DIR --kit-objects 10 --out out/capture-only
    python benchmarks/capture_only.py --urdfs 800:812 --methods network,both --no-given --no-oracle --out out/co
    python benchmarks/capture_only.py --urdfs 812:832 --kit DIR --kit-first 4 --kit-objects 8 \\
        --methods network-first,reconstruct --no-given --out out/co

Per unseen test object (urdfs 800–999, any mesh):

1. the object is settled in the realistic world and its overhead view, as the world's depth sensor reports it,
   is written as a user's capture: a 16-bit PNG in millimetres (0: no reading) and a camera JSON;
2. ``grasprefine plan`` runs on those two files in a process of its own that is never told the object
   (``--top 1``, ``--budget``), once per method of ``--methods`` (default: the default method); its wall time is
   the time per capture; unless ``--no-given``, a second plan of the first method is also given the object's true
   mass and friction (``--mass-kg``, ``--friction``: a user who weighed it);
3. each plan's top grasp, the labeller's first candidate on the same capture (the best geometric candidate a
   user gets without refinement) and, unless ``--no-oracle``, the oracle's grasp (robust refinement on the
   *true* mesh: every candidate's robust estimate, CEM from the best one at the same budget when it is not a
   robust success) are each executed on the
   true object with ``--samples`` fresh uncertainty samples (seed 1000, never used by any search), all of them
   drawn (no sequential stop). A grasp is executed from its rectangle in the capture, which is the true scene's
   image, so the true scene's image→world mapping sets its height; the table says how far the plan's own grasp
   height was from it.

Prints one row per object and a summary: the median true robust success of each (over the objects it planned,
and over all with a failed plan as 0), paired wins and losses of each plan against the geometric candidate,
the plans' medians as a share of the oracle's, and the median wall time per capture of each method (without
given material).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from grasprefine.agents import make_refiner, run_refiner
from grasprefine.evaluation import ObjectClass, evaluate_object
from grasprefine.labeling import label_image
from grasprefine.labeling.capture import load_capture
from grasprefine.objectives import make_objective
from grasprefine.objectives.robust import RobustConfig, estimate_robust
from grasprefine.planning import METHODS, PlanConfig
from grasprefine.refinement import RefinementSession
from grasprefine.sim import Engine, SimConfig, make_engine
from grasprefine.types import GraspRect, GraspRefineError

FRESH_SEED = 1000
"""Seed of the samples every grasp is judged on: no search below uses it."""


@dataclass(frozen=True)
class Row:
    """One object's grasps judged on the true object (p: successes / samples; None: no such grasp or not run).

    Attributes:
        plans: p of each plan's top grasp, by its column name (the method; ``… given`` with true material).
        seconds: wall time of each method's plan (without given material).
        height_error_mm: the first method's grasp height minus the true scene's, millimetres.
    """

    spec: str
    geometric: float | None
    plans: dict[str, float | None]
    oracle: float | None
    seconds: dict[str, float]
    height_error_mm: float | None
    note: str = ""


def write_capture(sim: Engine, folder: Path) -> tuple[Path, Path]:
    """The sensed overhead depth as a 16-bit PNG (millimetres, 0 where missing) and its camera file."""
    folder.mkdir(parents=True, exist_ok=True)
    depth = sim.sensed_depth(0)
    millimetres = np.nan_to_num(np.round(depth * 1000.0), nan=0.0).astype(np.uint16)
    cv2.imwrite(str(folder / "depth.png"), millimetres)
    camera = sim.camera
    settings = {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx - 0.5, "cy": camera.cy - 0.5}  # OpenCV's
    settings |= {"width": camera.width, "height": camera.height, "height_m": camera.position[2]}
    (folder / "camera.json").write_text(json.dumps(settings, indent=2) + "\n")
    return folder / "depth.png", folder / "camera.json"


def true_p(sim: Engine, rect: GraspRect | None, samples: int) -> float | None:
    """``rect``'s robust success on the true object over ``samples`` fresh samples, all drawn."""
    if rect is None:
        return None
    config = RobustConfig(max_samples=samples, min_samples=samples, batch=samples)
    return estimate_robust(sim, rect, config, seed=FRESH_SEED, sequential=False, workers=2).p


def oracle_rect(spec: str, config: SimConfig, budget: int) -> GraspRect | None:
    """The best grasp robust refinement finds with the true mesh: the best candidate by its robust estimate,
    refined by CEM at ``budget`` samples when it is not a robust success."""
    objective = make_objective("robust")
    evaluation, sim, _ = evaluate_object(spec, sim_config=config, objective=objective, workers=2)
    if sim is None or evaluation.object_class not in (ObjectClass.GRASPABLE, ObjectClass.UNGRASPABLE_GEOMETRY):
        return None
    best = max(evaluation.judgements, key=lambda e: (e.success, e.p, e.score))
    if best.success:
        return best.rect
    session = RefinementSession(sim, best.rect, objective, seed=0, budget=budget)
    return run_refiner(make_refiner("cem"), session, seed=0).best


def run_plan(
    depth: Path, camera: Path, method: str, budget: int, out: Path, *given: str
) -> tuple[dict | None, float, str]:
    """``grasprefine plan --json --top 1 --method METHOD`` on the capture files (with the options ``given``),
    in a process of its own."""
    command = [sys.executable, "-m", "grasprefine", "plan", "--depth", str(depth), "--camera", str(camera)]
    command += ["--method", method, "--top", "1", "--budget", str(budget), "--out", str(out), "--json", *given]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        return None, seconds, done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"
    return json.loads(done.stdout), seconds, ""


def _top(plan: dict | None) -> GraspRect | None:
    return GraspRect(*plan["grasps"][0]["rect"]) if plan and plan["grasps"] else None


def judge_object(spec: str, args: argparse.Namespace) -> Row:
    """The grasps of one object, judged on the true object."""
    config = SimConfig(world="realistic")
    sim = make_engine(spec, config)
    folder = args.out / "captures" / spec.replace(":", "_").replace("/", "_")
    depth, camera = write_capture(sim, folder)
    plans, seconds, errors, documents = {}, {}, [], {}
    for method in args.methods:
        plan, seconds[method], error = run_plan(depth, camera, method, args.budget, folder / f"plan-{method}")
        plans[method] = true_p(sim, _top(plan), args.samples)
        errors.append(error)
        documents[method] = plan
    if args.given:
        material = sim.object_material  # what a user who weighed the object and knows its material would give
        known = ("--mass-kg", f"{material.mass_kg:.4f}", "--friction", f"{material.friction:.3f}")
        method = args.methods[0]
        given, _, given_error = run_plan(depth, camera, method, args.budget, folder / f"plan-{method}-given", *known)
        plans[f"{method} given"] = true_p(sim, _top(given), args.samples)
        errors.append(given_error)
    capture = load_capture(depth, camera)  # what the user's files hold: millimetres, OpenCV intrinsics
    labels = label_image(capture.depth_m, capture.camera, config.gripper.max_opening, config.gripper.pad_size)
    geometric = labels.candidates[0].rect if labels.candidates else None
    height_error = None
    first = documents[args.methods[0]]
    if _top(first) is not None:
        plan_z = first["grasps"][0]["camera"]["centre_m"][2]
        true_z = sim.camera.position[2] - sim.to_world(_top(first)).position[2]  # depth of the true grasp point
        height_error = (plan_z - true_z) * 1000.0
    oracle = true_p(sim, oracle_rect(spec, config, args.budget), args.samples) if args.oracle else None
    return Row(
        spec,
        true_p(sim, geometric, args.samples),
        plans,
        oracle,
        seconds,
        height_error,
        "; ".join(e for e in errors if e),
    )


def objects(args: argparse.Namespace) -> list[str]:
    first, stop = (int(v) for v in args.urdfs.split(":"))
    specs = [f"urdfs:{i}" for i in range(first, stop)]
    if args.kit is not None:
        specs += [str(p) for p in sorted(args.kit.glob("*.obj"))[args.kit_first : args.kit_first + args.kit_objects]]
    return specs


def fmt(p: float | None) -> str:
    return "–" if p is None else f"{p:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--urdfs", default="800:810", help="urdfs objects FIRST:STOP (test objects: 800–999)")
    parser.add_argument("--kit", type=Path, help="also the meshes of this folder (e.g. the Dex-Net KIT meshes)")
    parser.add_argument("--kit-objects", type=int, default=10, help="how many of them (by file name)")
    parser.add_argument("--kit-first", type=int, default=0, help="how many of them to skip first (by file name)")
    parser.add_argument("--budget", type=int, default=PlanConfig.budget, help="refinement samples of plan and oracle")
    parser.add_argument("--samples", type=int, default=50, help="fresh samples each grasp is judged on")
    parser.add_argument("--methods", default=PlanConfig.method, help="comma-separated plan methods, a column each")
    parser.add_argument("--no-given", dest="given", action="store_false", help="no plan with the true material")
    parser.add_argument("--no-oracle", dest="oracle", action="store_false", help="no oracle (refinement on the mesh)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the captures and the plans")
    args = parser.parse_args()
    args.methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in args.methods if m not in METHODS]
    if unknown or not args.methods:
        parser.error(f"--methods: choose from {', '.join(METHODS)}")
    columns = [*args.methods, *([f"{args.methods[0]} given"] if args.given else [])]
    rows = []
    header = ["object", "geometric p", *(f"plan p ({c})" for c in columns), "oracle p"]
    header += [*(f"{m} s" for m in args.methods), f"{args.methods[0]} height − true (mm)", "note"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header), flush=True)
    for spec in objects(args):
        try:
            row = judge_object(spec, args)
        except GraspRefineError as error:
            print("| " + " | ".join([spec, *["–"] * (len(header) - 2), str(error)]) + " |", flush=True)
            continue
        rows.append(row)
        height = "–" if row.height_error_mm is None else f"{row.height_error_mm:+.1f}"
        cells = [spec, fmt(row.geometric), *(fmt(row.plans[c]) for c in columns), fmt(row.oracle)]
        cells += [*(f"{row.seconds[m]:.1f}" for m in args.methods), height, row.note]
        print("| " + " | ".join(cells) + " |", flush=True)
    summarise(rows, columns)


def summarise(rows: list[Row], columns: list[str]) -> None:
    """Medians (over the objects each grasp exists for), paired counts and the time per capture."""

    def median(values: list[float | None]) -> float:
        present = [v for v in values if v is not None]
        return statistics.median(present) if present else math.nan

    oracle = median([r.oracle for r in rows])
    print()
    print(f"objects: {len(rows)}; median true robust success: geometric {median([r.geometric for r in rows]):.2f}, "
          f"oracle {'not run' if math.isnan(oracle) else f'{oracle:.2f}'}")  # fmt: skip
    for name in columns:
        plans = [r.plans[name] for r in rows]
        both = zip(plans, [r.geometric for r in rows], strict=True)
        paired = [(p, g) for p, g in both if p is not None and g is not None]
        better, worse = sum(p > g for p, g in paired), sum(p < g for p, g in paired)
        share = "" if math.isnan(oracle) else f" ({median(plans) / oracle:.2f} of the oracle's)"
        failed_as_zero = median([0.0 if p is None else p for p in plans])  # a user gets no grasp from a failed plan
        print(f"plan ({name}): {sum(p is not None for p in plans)} of {len(plans)} planned, median {median(plans):.2f}"
              f"{share}, {failed_as_zero:.2f} over all {len(plans)} with a failed plan as 0; against the geometric "
              f"candidate, paired: better {better}, equal {len(paired) - better - worse}, worse {worse} "
              f"(of {len(paired)})")  # fmt: skip
    for method in (c for c in columns if not c.endswith(" given")):
        print(f"plan wall time per capture ({method}): median {median([r.seconds[method] for r in rows]):.1f} s")


if __name__ == "__main__":
    main()
