"""From one overhead capture to ranked grasps an arm can execute, with no model of the object.

``reconstruct`` (the one method so far): the capture becomes a 2.5D solid (:mod:`.reconstruct`); that solid is
dropped, as it was seen, into the chosen world; the labeller's candidates on its overhead image are judged by the
robust objective (each a sequential estimate over the uncertainty model's samples); when none is a robust
success the best one is refined (CEM by default) and verified on fresh samples. Every grasp is then mapped back
into the capture: its rectangle in the capture's pixels, its pose in the camera frame, and in the robot's frame
when the camera-to-robot transform is given.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from grasprefine.agents import make_refiner, run_refiner
from grasprefine.evaluation import ObjectClass, evaluate_object
from grasprefine.labeling.capture import Capture
from grasprefine.labeling.config import LabelerConfig
from grasprefine.objectives import make_objective
from grasprefine.objectives.robust import RobustConfig, RobustEstimate
from grasprefine.objects import ObjectConfig
from grasprefine.objects.meshfile import DecompositionConfig, default_cache_dir
from grasprefine.planning.reconstruct import ASSUMPTIONS, Reconstruction, ReconstructionConfig, reconstruct
from grasprefine.refinement import RefinementSession
from grasprefine.sim import SimConfig
from grasprefine.sim.engine import Engine
from grasprefine.types import GraspRect, GraspRefineError, WorldGrasp

METHODS = {
    "reconstruct": "a 2.5D model of the object from the capture, robust refinement in simulation on it",
}
"""The ways ``plan`` judges a grasp, with what each means."""

RECONSTRUCTION_DECOMPOSITION = DecompositionConfig(resolution=1000, mcts_iterations=20)
"""CoACD settings for a reconstructed solid: a quarter of the default's search, which on a 2.5D solid gives the
same tightness (convex hulls 4 % above the solid's volume on urdfs:3's reconstruction, against 4.3 % at the
defaults) in 5 s instead of 18 s."""


class PlanError(GraspRefineError):
    """The capture gave no grasp to plan: the reason names what is missing."""


@dataclass(frozen=True)
class PlanConfig:
    """How a capture is planned.

    Attributes:
        method: a name of :data:`METHODS`.
        refiner: the refiner that improves the best candidate when it is not a robust success.
        budget: uncertainty samples the refiner's search may simulate.
        top: grasps returned, best first.
        seed: seed of the sensor noise, the uncertainty samples and the refiner.
        workers: threads for the simulated samples (None: one per core).
        robust: the robust objective's settings (target p, samples, verification).
        reconstruction: how the solid is made.
        decomposition: CoACD's settings for the solid.
    """

    method: str = "reconstruct"
    refiner: str = "cem"
    budget: int = 1000
    top: int = 5
    seed: int = 0
    workers: int | None = None
    robust: RobustConfig = field(default_factory=RobustConfig)
    reconstruction: ReconstructionConfig = field(default_factory=ReconstructionConfig)
    decomposition: DecompositionConfig = RECONSTRUCTION_DECOMPOSITION

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.top < 1:
            raise ValueError(f"top must be at least 1, got {self.top}")


@dataclass(frozen=True)
class GraspPose:
    """A parallel-jaw grasp in one frame, metres.

    Attributes:
        centre_m: the point between the fingertips at the grasp.
        approach: unit vector the gripper moves along to reach the grasp (towards the table).
        closing_axis: unit vector from one jaw to the other.
        opening_m: the jaws' opening before they close.
    """

    centre_m: tuple[float, float, float]
    approach: tuple[float, float, float]
    closing_axis: tuple[float, float, float]
    opening_m: float

    def transformed(self, transform: np.ndarray) -> GraspPose:
        """The same grasp in the frame ``transform`` (4×4) maps this one's points into."""
        rotation, translation = transform[:3, :3], transform[:3, 3]
        return GraspPose(
            _tuple(rotation @ self.centre_m + translation),
            _tuple(rotation @ self.approach),
            _tuple(rotation @ self.closing_axis),
            self.opening_m,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, 0.1 mm precision."""
        return {
            "centre_m": [round(v, 4) for v in self.centre_m],
            "approach": [round(v, 4) for v in self.approach],
            "closing_axis": [round(v, 4) for v in self.closing_axis],
            "opening_m": round(self.opening_m, 4),
        }


@dataclass(frozen=True)
class PlannedGrasp:
    """One grasp of a plan.

    Attributes:
        rect: its rectangle in the capture's pixels (x, y, θ counter-clockwise on screen, opening w).
        camera: its pose in the capture's camera frame (OpenCV axes).
        robot: its pose in the robot's frame (None without the camera-to-robot transform).
        estimate: its robust estimate on the reconstruction (the refined grasp's: its fresh verification).
        source: where it came from (``candidate N`` of the labeller, or ``refined by NAME from candidate N``).
    """

    rect: GraspRect
    camera: GraspPose
    robot: GraspPose | None
    estimate: RobustEstimate
    source: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``rect`` (pixels, degrees), ``camera`` and ``robot`` poses, ``p`` with ``ci``,
        ``samples`` and ``successes``, ``judged_by`` and ``source``."""
        low, high = self.estimate.ci
        return {
            "rect": [round(v, 2) for v in self.rect.as_tuple()],
            "camera": self.camera.to_dict(),
            "robot": None if self.robot is None else self.robot.to_dict(),
            "p": round(self.estimate.p, 4),
            "ci": [round(low, 4), round(high, 4)],
            "samples": self.estimate.samples,
            "successes": self.estimate.successes,
            "judged_by": "simulation on the reconstruction",
            "source": self.source,
        }


@dataclass(frozen=True)
class Plan:
    """Ranked grasps for one capture.

    Attributes:
        method: how the grasps were judged (a name of :data:`METHODS`).
        world: the world they were judged in.
        grasps: best first (robust successes first, then by estimated p).
        candidates: labeller candidates found on the reconstruction's image.
        reconstruction: the solid's figures: ``height_m``, ``footprint_cm2``, ``volume_cm3``, ``mass_kg``,
            ``pieces``, ``mesh`` (its file).
        assumptions: what the reconstruction cannot know.
        seconds: wall time per stage.
    """

    method: str
    world: str
    grasps: tuple[PlannedGrasp, ...]
    candidates: int
    reconstruction: dict[str, Any]
    assumptions: tuple[str, ...] = ASSUMPTIONS
    seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready; the keys are documented in the README (``plan --json``)."""
        return {
            "method": self.method,
            "world": self.world,
            "grasps": [g.to_dict() for g in self.grasps],
            "candidates": self.candidates,
            "reconstruction": self.reconstruction,
            "assumptions": list(self.assumptions),
            "seconds": {k: round(v, 2) for k, v in self.seconds.items()},
        }


def _tuple(vector: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(v) for v in vector)  # type: ignore[return-value]


def _quaternion_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def capture_pose(world: WorldGrasp, sim: Engine, reconstruction: Reconstruction) -> GraspPose:
    """A grasp executed on the reconstruction in ``sim`` as a pose in the capture's camera frame: through the
    object's resting pose in the simulation (its body frame is the reconstruction's table frame) and the table
    frame's place in the camera."""
    rest = _quaternion_matrix(sim.settle.quaternion)
    table_from_sim = np.eye(4)
    table_from_sim[:3, :3] = rest.T
    table_from_sim[:3, 3] = -rest.T @ np.asarray(sim.settle.position)
    in_sim = GraspPose(world.position, (0.0, 0.0, -1.0), (math.cos(world.yaw), math.sin(world.yaw), 0.0), world.opening)
    return in_sim.transformed(reconstruction.camera_from_table @ table_from_sim)


def capture_rect(pose: GraspPose, capture: Capture) -> GraspRect:
    """The rectangle a camera-frame grasp draws in the capture: its centre projected, its jaws' tips
    projected for the angle and the opening in pixels."""
    camera = capture.camera

    def project(point: np.ndarray) -> np.ndarray:
        return np.array([camera.fx * point[0] / point[2] + camera.cx, camera.fy * point[1] / point[2] + camera.cy])

    centre, axis = np.asarray(pose.centre_m), np.asarray(pose.closing_axis)
    tips = [project(centre + sign * pose.opening_m / 2 * axis) for sign in (-1.0, 1.0)]
    u, v = project(centre)
    du, dv = tips[1] - tips[0]
    theta = math.degrees(math.atan2(-dv, du))  # counter-clockwise on screen: image rows grow downwards
    theta = (theta + 90.0) % 180.0 - 90.0  # a parallel-jaw grasp is the same turned by 180°
    return GraspRect(float(u), float(v), theta, float(math.hypot(du, dv)))


def mesh_path(reconstruction: Reconstruction, cache_dir: Path | None = None) -> Path:
    """Where the solid is written: named by its height map, so a repeated capture reuses its decomposition."""
    digest = hashlib.sha256(np.round(reconstruction.heights, 5).tobytes()).hexdigest()[:16]
    return (cache_dir or default_cache_dir()) / "captures" / f"{digest}.obj"


def plan_capture(
    capture: Capture,
    config: PlanConfig | None = None,
    sim_config: SimConfig | None = None,
    extrinsics: np.ndarray | None = None,
    labeler: LabelerConfig | None = None,
    progress: Callable[[str], None] | None = None,
    cache_dir: Path | None = None,
) -> Plan:
    """Plan ``capture`` (module docstring) in the world and with the gripper of ``sim_config`` (default: the
    realistic world, the default gripper); ``extrinsics`` is the 4×4 camera-to-robot transform, metres.

    Raises:
        CaptureError: no object stands above the table in the capture.
        PlanError: the reconstruction exceeds the gripper, or the labeller finds no candidate on it.
    """
    config = config or PlanConfig()
    say = progress or (lambda _: None)
    seconds: dict[str, float] = {}
    started = time.perf_counter()
    say("reconstructing the object from the capture")
    rec = reconstruct(capture, labeler, config.reconstruction)
    path = rec.write(mesh_path(rec, cache_dir))
    seconds["reconstruct"] = time.perf_counter() - started
    base = sim_config or SimConfig(world="realistic")
    sim_config = replace(base, scene=replace(base.scene, drop_pose="as_loaded"))  # it must rest as it was seen
    objects = ObjectConfig(
        materials=sim_config.settings.materials, decomposition=config.decomposition, cache_dir=cache_dir
    )
    objective = make_objective("robust", config.robust)
    say("judging the candidates on the reconstruction")
    evaluation, sim, _ = evaluate_object(
        str(path), seed=config.seed, workers=config.workers, sim_config=sim_config, labeler_config=labeler,
        object_config=objects, objective=objective,
    )  # fmt: skip
    seconds |= evaluation.seconds
    if sim is None or evaluation.object_class not in (ObjectClass.GRASPABLE, ObjectClass.UNGRASPABLE_GEOMETRY):
        raise PlanError(f"no grasp to plan: {evaluation.reason or evaluation.object_class}")
    judged = list(zip(evaluation.judgements, range(len(evaluation.judgements)), strict=True))
    judged.sort(key=lambda pair: (pair[0].success, pair[0].p, pair[0].score), reverse=True)
    found: list[tuple[RobustEstimate, str]] = [(estimate, f"candidate {index}") for estimate, index in judged]
    best, best_index = judged[0]
    if not best.success and config.budget > 0:
        say(f"refining candidate {best_index} with {config.refiner} ({config.budget} samples at most)")
        began = time.perf_counter()
        session = RefinementSession(sim, best.rect, objective, seed=config.seed, budget=config.budget)
        result = run_refiner(make_refiner(config.refiner), session, seed=config.seed)
        seconds["refine"] = time.perf_counter() - began
        if result.verification is not None:
            found.insert(0, (result.verification, f"refined by {config.refiner} from candidate {best_index}"))
            found.sort(key=lambda pair: (pair[0].success, pair[0].p), reverse=True)
    grasps = []
    for estimate, source in found[: config.top]:
        camera_pose = capture_pose(estimate.world, sim, rec)
        robot = None if extrinsics is None else camera_pose.transformed(extrinsics)
        grasps.append(PlannedGrasp(capture_rect(camera_pose, capture), camera_pose, robot, estimate, source))
    seconds["total"] = time.perf_counter() - started
    figures = {
        "height_m": round(rec.height_m, 4),
        "footprint_cm2": round(rec.footprint_m2 * 1e4, 2),
        "volume_cm3": round(float(rec.mesh.volume) * 1e6, 2),
        "mass_kg": round(sim.object.mass_kg, 4),
        "pieces": len(sim.object.pieces),
        "mesh": str(path),
    }
    return Plan(config.method, sim_config.world, tuple(grasps), len(evaluation.candidates), figures, seconds=seconds)
