"""Physical sensitivity of geometric candidates: object friction, torsional friction, grip force, mass, sensor.

    nice -n 5 python benchmarks/sensitivity.py --urdfs 100 --dexnet data/dexnet_kit \\
        --workers 2 --pybullet --out /tmp/sensitivity --figure docs/figures/sensitivity.png

Base: the ``realistic`` world (the object's friction decides every contact of the object; the random URDFs
state μ 1.0 and 0.1 kg, meshes get μ 0.5 and 1000 kg/m³). One factor is swept at a time around the base:
the object's sliding friction (every object's material overridden), its torsional friction (metres, the
resistance to a turn about the pads' contact normal; overridden likewise), the grip force, the object's mass
(mass and any stated inertia scaled together) and the sensor model on/off; the ``paper`` world is the
reference.

Per object the base simulator is built once (settled, rendered), the labeller runs once on the sensed depth
(and once on the exact depth for "sensor off"), and the same candidates are then tried with N = 3 seeded
trials under every physics setting. Friction, mass and grip force change the MuJoCo model, so each such
setting builds its own simulator (it re-settles the object from the same drop pose, and the candidates are
mapped to the world through that simulator's own image); the image is not re-labelled, so every physics
setting tries exactly the base candidates. ``paper`` is evaluated from scratch (its drop pose, scene and
exact depth differ). With ``--pybullet`` the base candidates of the first ``--pybullet-objects`` objects of
each set are re-run in PyBullet with the same seeded perturbations and the success labels compared.

Reported per setting and object set: candidates tried, failed candidates / tried, objects ungraspable by
geometry / objects with candidates, objects without candidates, excluded too wide, errors. The raw
per-object results go to ``--out``/sensitivity.json, the tables to ``--out``/sensitivity.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from grasprefine.evaluation import evaluate_object, label_simulator_image
from grasprefine.labeling import label_image
from grasprefine.sim import GraspSimulator, SimConfig
from grasprefine.sim.pybullet_backend import PyBulletGraspSimulator
from grasprefine.sim.trial import Perturbation
from grasprefine.stats import wilson_interval
from grasprefine.types import GraspRefineError

TRIALS = 3
SEED = 0
FRICTIONS = (0.3, 0.5, 0.7, 1.0)
TORSIONALS = (0.0025, 0.005, 0.01)
"""Torsional friction coefficients swept, metres: half, once and twice MuJoCo's default 0.005."""
FORCES = (5.0, 10.0, 20.0, 40.0)
MASS_SCALES = (0.5, 1.0, 2.0)
BASE_FORCE = 20.0
OVERRIDE_SOURCE = "sensitivity benchmark override"


def _setting_names() -> list[str]:
    return (
        ["base"]
        + [f"friction={f}" for f in FRICTIONS]
        + [f"torsional={t}" for t in TORSIONALS]
        + [f"force={f:g}" for f in FORCES]
        + [f"mass×{m:g}" for m in MASS_SCALES]
        + ["sensor=off", "paper"]
    )


def _with_friction(obj, friction: float):
    material = dataclasses.replace(obj.material, friction=friction, friction_source=OVERRIDE_SOURCE)
    return dataclasses.replace(obj, material=material)


def _with_torsional(obj, torsional: float):
    material = dataclasses.replace(obj.material, spinning_friction=torsional, spinning_friction_source=OVERRIDE_SOURCE)
    return dataclasses.replace(obj, material=material)


def _with_mass(obj, scale: float):
    material = dataclasses.replace(obj.material, mass_kg=obj.material.mass_kg * scale, mass_source=OVERRIDE_SOURCE)
    inertia = None if obj.inertia is None else obj.inertia * scale
    return dataclasses.replace(obj, material=material, inertia=inertia)


def _row(sim: GraspSimulator | None, rects, labels_reason: str = "", error: str = "") -> dict:
    """Try ``rects`` on ``sim`` and classify the object as evaluate_object does."""
    if error:
        return {"class": "error", "reason": error, "success": []}
    if sim.exceeds_gripper:
        return {"class": "excluded_too_wide", "reason": f"min width {sim.min_width_m * 1000:.0f} mm", "success": []}
    if not rects:
        return {"class": "no_candidates", "reason": labels_reason, "success": []}
    results = sim.evaluate_many(rects, trials=TRIALS, seed=SEED, workers=1)
    success = [r.success for r in results]
    return {
        "class": "graspable" if any(success) else "ungraspable_geometry",
        "reason": "",
        "success": success,
        "trial_successes": [sum(t.success for t in r.trials) for r in results],
        "mass_kg": sim.object.material.mass_kg,
        "friction": sim.object.material.friction,
    }


def _variant(obj, config: SimConfig, rects, reason: str) -> dict:
    try:
        sim = GraspSimulator(obj, config)
    except GraspRefineError as exc:
        return _row(None, rects, error=str(exc))
    try:
        return _row(sim, rects, reason)
    finally:
        sim.close()


def _one(spec: str, pybullet: bool) -> dict:
    """Every setting of one object."""
    started = time.perf_counter()
    config = SimConfig(world="realistic")
    out: dict = {"object": spec, "settings": {}}
    settings = out["settings"]
    try:
        sim = GraspSimulator(spec, config)
    except GraspRefineError as exc:
        for name in _setting_names()[:-1]:
            settings[name] = _row(None, [], error=str(exc))
        sim = None
    if sim is not None:
        on = label_simulator_image(sim, seed=SEED)
        gripper = config.gripper
        off = label_image(sim.image.depth, sim.camera, gripper.max_opening, gripper.pad_size)
        rects = [c.rect for c in on.candidates]
        out["candidates"] = [list(r.as_tuple()) for r in rects]
        base = _row(sim, rects, on.reason)
        settings["base"] = base
        settings["sensor=off"] = _row(sim, [c.rect for c in off.candidates], off.reason)
        base_friction = sim.object.material.friction
        out["base_material"] = {"mass_kg": sim.object.material.mass_kg, "friction": base_friction}
        for f in FRICTIONS:
            same = abs(f - base_friction) < 1e-12
            variant = None if same else _with_friction(sim.object, f)
            settings[f"friction={f}"] = base if same else _variant(variant, config, rects, on.reason)
        base_torsional = sim.object.material.spinning_friction
        out["base_material"]["spinning_friction"] = base_torsional
        for t in TORSIONALS:
            same = abs(t - base_torsional) < 1e-12
            variant = None if same else _with_torsional(sim.object, t)
            settings[f"torsional={t}"] = base if same else _variant(variant, config, rects, on.reason)
        for force in FORCES:
            grip = dataclasses.replace(config.gripper, grip_force=force)
            settings[f"force={force:g}"] = (
                base
                if force == BASE_FORCE
                else _variant(sim.object, dataclasses.replace(config, gripper=grip), rects, on.reason)
            )
        for m in MASS_SCALES:
            variant = None if m == 1.0 else _with_mass(sim.object, m)
            settings[f"mass×{m:g}"] = base if m == 1.0 else _variant(variant, config, rects, on.reason)
        if pybullet and rects and not sim.exceeds_gripper:
            engine = PyBulletGraspSimulator(sim.object, config)
            labels = []
            for rect in rects:
                world = sim.to_world(rect)
                trials = [engine.execute(world, Perturbation.draw(config.trial, SEED, i)) for i in range(TRIALS)]
                labels.append(all(t.success for t in trials))
            out["pybullet"] = {"success": labels}
        sim.close()
    paper, _, _ = evaluate_object(spec, trials=TRIALS, seed=SEED, workers=1, sim_config=SimConfig(world="paper"))
    settings["paper"] = {
        "class": str(paper.object_class),
        "reason": paper.reason,
        "success": [r.success for r in paper.results],
    }
    out["seconds"] = time.perf_counter() - started
    return out


def summarise(rows: list[dict], setting: str) -> dict:
    """Counts of one setting over one object set."""
    classes = [r["settings"][setting]["class"] for r in rows]
    tried = sum(len(r["settings"][setting]["success"]) for r in rows)
    failed = sum(sum(not s for s in r["settings"][setting]["success"]) for r in rows)
    with_candidates = sum(c in ("graspable", "ungraspable_geometry") for c in classes)
    return {
        "objects": len(rows),
        "tried": tried,
        "failed": failed,
        "with_candidates": with_candidates,
        "ungraspable": classes.count("ungraspable_geometry"),
        "no_candidates": classes.count("no_candidates"),
        "excluded_too_wide": classes.count("excluded_too_wide"),
        "errors": classes.count("error"),
    }


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} = {100 * k / n:.1f} %" if n else f"{k}/0"


def table(name: str, rows: list[dict]) -> list[str]:
    lines = [
        f"**{name}** ({len(rows)} objects)",
        "",
        "| setting | failed candidates / tried | ungraspable by geometry / objects with candidates "
        "| no candidates | excluded too wide | errors |",
        "|---|---|---|---|---|---|",
    ]
    for setting in _setting_names():
        s = summarise(rows, setting)
        lines.append(
            f"| {setting} | {_pct(s['failed'], s['tried'])} | {_pct(s['ungraspable'], s['with_candidates'])} "
            f"| {s['no_candidates']} | {s['excluded_too_wide']} | {s['errors']} |"
        )
    return lines


def pybullet_agreement(rows: list[dict]) -> dict:
    """Confusion counts of MuJoCo (base, realistic) against PyBullet labels on the same candidates."""
    counts = {"both_success": 0, "both_fail": 0, "mujoco_only": 0, "pybullet_only": 0}
    for r in rows:
        if "pybullet" not in r:
            continue
        for m, p in zip(r["settings"]["base"]["success"], r["pybullet"]["success"], strict=True):
            if m == p:
                counts["both_success" if m else "both_fail"] += 1
            else:
                counts["mujoco_only" if m else "pybullet_only"] += 1
    total = sum(counts.values())
    agree = counts["both_success"] + counts["both_fail"]
    low, high = wilson_interval(agree, total)
    objects = sum("pybullet" in r for r in rows)
    return {**counts, "compared": total, "agree": agree, "wilson95": [low, high], "objects": objects}


def figure(all_rows: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = [
        ("object friction μ", [f"friction={f}" for f in FRICTIONS], list(FRICTIONS)),
        ("torsional friction (mm)", [f"torsional={t}" for t in TORSIONALS], [1000 * t for t in TORSIONALS]),
        ("grip force (N)", [f"force={f:g}" for f in FORCES], list(FORCES)),
        ("mass scale", [f"mass×{m:g}" for m in MASS_SCALES], list(MASS_SCALES)),
        ("sensor model", ["sensor=off", "base"], [0, 1]),
    ]
    fig, axes = plt.subplots(1, 5, figsize=(13.5, 2.9), sharey=True, dpi=80)
    styles = {"urdfs": "tab:blue", "dexnet_kit": "tab:orange"}
    for ax, (label, settings, xs) in zip(axes, factors, strict=True):
        for name, rows in all_rows.items():
            sums = [summarise(rows, s) for s in settings]
            failed = [s["failed"] / s["tried"] if s["tried"] else float("nan") for s in sums]
            ungr = [s["ungraspable"] / s["with_candidates"] if s["with_candidates"] else float("nan") for s in sums]
            color = styles.get(name)
            ax.plot(xs, failed, "o-", color=color, label=f"{name}: failed candidates")
            ax.plot(xs, ungr, "s--", color=color, label=f"{name}: ungraspable objects")
        ax.set_xlabel(label)
        if label == "sensor model":
            ax.set_xticks([0, 1], ["off", "on"])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction (realistic world)")
    axes[0].legend(fontsize=6.5, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--urdfs", type=int, default=100, help="urdfs:0 … urdfs:N-1")
    parser.add_argument("--dexnet", type=Path, default=Path("data/dexnet_kit"), help="KIT meshes")
    parser.add_argument("--workers", type=int, default=2, help="processes (one object each)")
    parser.add_argument("--pybullet", action="store_true", help="cross-check the base candidates in PyBullet")
    parser.add_argument("--pybullet-objects", type=int, default=30, help="first N objects of each set")
    parser.add_argument("--limit", type=int, default=None, help="only the first N objects of each set")
    parser.add_argument("--out", type=Path, default=Path("sensitivity_out"), help="folder for JSON and tables")
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/sensitivity.png"))
    args = parser.parse_args()
    datasets = {"urdfs": [f"urdfs:{i}" for i in range(args.urdfs)]}
    if args.dexnet.is_dir():
        datasets["dexnet_kit"] = [str(p) for p in sorted(args.dexnet.glob("*.obj"))]
    else:
        print(f"{args.dexnet} not found: skipping the KIT meshes")
    if args.limit is not None:
        datasets = {k: v[: args.limit] for k, v in datasets.items()}
    jobs = [
        (name, spec, args.pybullet and i < args.pybullet_objects)
        for name, specs in datasets.items()
        for i, spec in enumerate(specs)
    ]
    started = time.perf_counter()
    results: dict[str, dict[str, dict]] = {name: {} for name in datasets}
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_one, spec, pb): (name, spec) for name, spec, pb in jobs}
        for future in tqdm(as_completed(futures), total=len(futures), desc="objects"):
            name, spec = futures[future]
            results[name][spec] = future.result()
    wall = time.perf_counter() - started
    all_rows = {name: [results[name][s] for s in specs] for name, specs in datasets.items()}
    lines = [f"{len(jobs)} objects in {wall:.0f} s with {args.workers} processes ({os.cpu_count()} cores)", ""]
    for name, rows in all_rows.items():
        lines += [*table(name, rows), ""]
    if args.pybullet:
        for name, rows in all_rows.items():
            a = pybullet_agreement(rows)
            lines.append(
                f"PyBullet agreement, {name} ({a['objects']} objects): {_pct(a['agree'], a['compared'])} "
                f"[{100 * a['wilson95'][0]:.0f}, {100 * a['wilson95'][1]:.0f}] %; both succeed {a['both_success']}, "
                f"both fail {a['both_fail']}, MuJoCo only {a['mujoco_only']}, PyBullet only {a['pybullet_only']}"
            )
    text = "\n".join(lines)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensitivity.md").write_text(text + "\n")
    summary = {
        name: {
            "settings": {s: summarise(rows, s) for s in _setting_names()},
            **({"pybullet": pybullet_agreement(rows)} if args.pybullet else {}),
        }
        for name, rows in all_rows.items()
    }
    (args.out / "sensitivity.json").write_text(
        json.dumps({"wall_s": wall, "summary": summary, "objects": all_rows}, indent=1, ensure_ascii=False)
    )
    figure(all_rows, args.figure)


if __name__ == "__main__":
    main()
