"""Golden results: what a user relies on, recorded in readable JSON under ``tests/golden/``, compared with a tolerance.

Each case computes a small record from the current code: outcomes, success flags, object classes and sample
counts, which must match **exactly**, and scores, angles, positions and openings, which must match within
:data:`TOLERANCES`. The tolerances are far below anything a user reads (the CLI prints scores to 3 decimals,
openings to 0.1 mm) yet far above the last-digit drift of floating point between physics builds and CPUs (a
new MuJoCo release or another processor moves scores in the 10th digit), so the files survive an upgrade of the
lock and still fail as soon as a behaviour changes. Bit-for-bit replay is tested separately, on one machine
(``test_golden.py``: the same seed twice gives the same bytes).

Regenerate after a deliberate change of behaviour or of the lock (``requirements/README.md``)::

    .venv/bin/python tests/golden.py          # rewrites tests/golden/*.json; review the diff before committing
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"

TOLERANCES = {
    "score": 0.005,  # a trial's score (eq. 1) or a mean of them; 0.005 = 0.9° of object rotation
    "mean_score": 0.005,
    "rotation_deg": 0.9,  # the object's rotation during a trial, degrees
    "lift_m": 1e-4,  # metres
    "opening_m": 5e-5,  # the jaw opening, metres (0.05 mm)
    "rect": 0.05,  # a grasp rectangle's x, y, w (pixels) and θ (degrees)
}
"""Absolute tolerance per field name; every field not named here must be equal."""


def grasp_urdfs22() -> dict[str, Any]:
    """``grasprefine grasp urdfs:22 --rect 309.3 224.3 14.0 39.2`` (ideal profile, 3 trials, seed 0): a failed
    geometric candidate, the README's refinement start."""
    from grasprefine.sim import GraspSimulator
    from grasprefine.types import GraspRect

    result = GraspSimulator("urdfs:22").evaluate(GraspRect(309.3, 224.3, 14.0, 39.2), trials=3, seed=0)
    return _grasp_record(result)


def evaluation_urdfs22() -> dict[str, Any]:
    """``grasprefine evaluate urdfs:22`` (ideal profile): the labeller's candidates, each tried 3 times, and the
    object's class; its candidates end in every outcome but ``dropped``, one of them in two."""
    from grasprefine.evaluation import evaluate_object

    evaluation, _, _ = evaluate_object("urdfs:22", workers=1)
    return _evaluation_record(evaluation)


def evaluation_realistic_urdfs22() -> dict[str, Any]:
    """``grasprefine evaluate urdfs:22 --profile realistic``: sourced materials, the object's own friction and the
    sensed depth image the labeller sees."""
    from grasprefine.evaluation import evaluate_object
    from grasprefine.sim import SimConfig

    evaluation, _, _ = evaluate_object("urdfs:22", workers=1, sim_config=SimConfig(profile="realistic"))
    return _evaluation_record(evaluation)


def robust_bar() -> dict[str, Any]:
    """The sequential robust estimate (default settings, seed 0) of a grasp across the middle of a 20 cm bar."""
    from grasprefine.robust import estimate_robust
    from grasprefine.sim import GraspSimulator
    from grasprefine.types import GraspRect

    estimate = estimate_robust(GraspSimulator("box:0.2x0.03x0.03"), GraspRect(320, 240, 90, 50))
    return {
        "samples": estimate.samples,
        "successes": estimate.successes,
        "decision": estimate.decision,
        "success": estimate.success,
        "mean_score": estimate.mean_score,
        "outcomes": [str(t.outcome) for t in estimate.trials],
    }


def _evaluation_record(evaluation: Any) -> dict[str, Any]:
    payload = evaluation.to_dict()
    return {
        "class": payload["class"],
        "reason": payload["reason"],
        "best_index": payload["best_index"],
        "candidates": [
            {
                "rect": c["rect"],
                "provenance": c["provenance"],
                "keypoint_kind": c["keypoint_kind"],
                "success": c["success"],
                "outcomes": c["outcomes"],
                "score": c["score"],
            }
            for c in payload["candidates"]
        ],
    }


def _grasp_record(result: Any) -> dict[str, Any]:
    return {
        "success": result.success,
        "score": result.score,
        "opening_m": result.world.opening,
        "trials": [
            {
                "outcome": str(t.outcome),
                "success": t.success,
                "score": t.score,
                "rotation_deg": t.rotation_deg,
                "lift_m": t.lift_m,
            }
            for t in result.trials
        ],
    }


CASES: dict[str, Callable[[], dict[str, Any]]] = {
    f.__name__: f for f in (grasp_urdfs22, evaluation_urdfs22, evaluation_realistic_urdfs22, robust_bar)
}
"""Every golden case by the name of its file (``tests/golden/NAME.json``)."""


def differences(actual: Any, golden: Any, path: str = "", key: str = "") -> list[str]:
    """Where ``actual`` departs from ``golden``: one line per field, with both values (empty when they match).

    Floats under a key of :data:`TOLERANCES` (or in a list under it) may differ by that much; every other value,
    the length of every list and the keys of every table must be equal.
    """
    if isinstance(golden, dict):
        if not isinstance(actual, dict) or set(actual) != set(golden):
            keys = sorted(actual) if isinstance(actual, dict) else actual
            return [f"{path or '.'}: keys {keys!r} != {sorted(golden)}"]
        return [line for k in golden for line in differences(actual[k], golden[k], f"{path}.{k}", k)]
    if isinstance(golden, list):
        if not isinstance(actual, list) or len(actual) != len(golden):
            return [f"{path}: {actual!r} != {golden!r}"]
        pairs = enumerate(zip(actual, golden, strict=True))
        return [line for i, (a, g) in pairs for line in differences(a, g, f"{path}[{i}]", key)]
    tolerance = TOLERANCES.get(key)
    numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (actual, golden))
    if tolerance is not None and numbers:
        return (
            []
            if math.isclose(actual, golden, rel_tol=0.0, abs_tol=tolerance)
            else [f"{path}: {actual!r} differs from {golden!r} by more than {tolerance}"]
        )
    return [] if actual == golden and type(actual) is type(golden) else [f"{path}: {actual!r} != {golden!r}"]


def load(name: str) -> dict[str, Any]:
    """The recorded golden record of case ``name``."""
    return json.loads((GOLDEN_DIR / f"{name}.json").read_text())


def write(names: list[str]) -> None:
    """Compute and write the golden files of ``names`` (every case when empty)."""
    GOLDEN_DIR.mkdir(exist_ok=True)
    for name in names or CASES:
        (GOLDEN_DIR / f"{name}.json").write_text(json.dumps(CASES[name](), indent=2) + "\n")
        print(f"wrote {GOLDEN_DIR / name}.json")


if __name__ == "__main__":
    unknown = [name for name in sys.argv[1:] if name not in CASES]
    if unknown:
        sys.exit(f"error: unknown golden case(s) {', '.join(unknown)}: choose from {', '.join(CASES)}")
    write(sys.argv[1:])
