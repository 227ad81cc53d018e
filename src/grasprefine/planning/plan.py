"""From one overhead capture to ranked grasps an arm can execute, with no model of the object.

Four methods (:data:`METHODS`):

* ``reconstruct`` (the default): the capture becomes a 2.5D solid (:mod:`.reconstruct`), dropped, as it was
  seen, into the chosen world; the labeller's candidates on its overhead image are judged by the robust objective
  in the labeller's order (each a sequential estimate over the uncertainty model's samples) until ``top`` of them
  are robust successes; when none is, the best one is refined (CEM by default) and verified on fresh samples;
* ``network``: the learned model of robust success judges grasps on crops of the capture (:mod:`.network`);
* ``network-first``: ``network``, and ``reconstruct`` for a capture the network cannot judge (no model for the
  world, no labeller candidate on the capture to start from, a view not from above);
* ``both``: the network's best proposals, judged on the reconstruction as ``reconstruct`` judges candidates.

Every grasp is mapped back into the capture: its rectangle in the capture's pixels, its pose in the camera
frame, and in the robot's frame when the camera-to-robot transform is given.
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import trimesh

from grasprefine.agents import REFINERS, make_refiner, run_refiner
from grasprefine.evaluation import label_simulator_image
from grasprefine.geometry import world_to_pixel
from grasprefine.labeling.capture import Capture, CaptureError
from grasprefine.labeling.config import LabelerConfig
from grasprefine.labeling.segment import Segmentation, segment_object
from grasprefine.objectives import budget_refusal, make_objective
from grasprefine.objectives.robust import RobustConfig, RobustEstimate, estimate_robust
from grasprefine.objects import ObjectConfig
from grasprefine.objects.meshfile import DecompositionConfig, default_cache_dir
from grasprefine.planning.network import (
    NetworkSearchConfig,
    NotOverheadError,
    check_overhead,
    network_search,
    rect_pose,
)
from grasprefine.planning.reconstruct import ASSUMPTIONS, Reconstruction, ReconstructionConfig, reconstruct
from grasprefine.refinement import RefinementSession
from grasprefine.sim import SimConfig
from grasprefine.sim.engine import Engine
from grasprefine.sim.engines import make_engine
from grasprefine.sim.worlds import COMMAND_WORLD
from grasprefine.types import GraspRect, GraspRefineError, WorldGrasp

if TYPE_CHECKING:
    from grasprefine.learning.model import SavedModel  # PyTorch: loaded only when a model is used

RECONSTRUCTION_DECOMPOSITION = DecompositionConfig(max_convex_hull=8, resolution=1000, mcts_iterations=20)
"""CoACD settings for a reconstructed solid: a fifth of the default's search and at most 8 pieces. On urdfs:3's
reconstruction, side by side: the defaults give 8 pieces whose hulls exceed the solid's volume by 4.3 % in 23 s,
these 8 pieces 5.3 % in 9 s (2 busy cores); every piece costs collision time in each of the hundreds of trials."""


class PlanError(GraspRefineError):
    """The capture gave no grasp to plan: the reason names what is missing."""


class NetworkUnavailableError(PlanError):
    """The network cannot judge this capture: no model ships for the world, or the labeller finds no candidate on
    the capture for its search to start from. ``problem`` says which, without the advice the message adds."""

    def __init__(self, problem: str, advice: str = "") -> None:
        super().__init__(f"{problem}: {advice}" if advice else problem)
        self.problem = problem


@dataclass(frozen=True)
class PlanConfig:
    """How a capture is planned.

    Attributes:
        method: a name of :data:`METHODS`.
        refiner: the refiner that improves the best candidate when it is not a robust success.
        refiner_config: its settings, an instance of its config class (e.g. ``CEMConfig``); None: its defaults.
        budget: uncertainty samples the refiner's search may simulate (the objective's centre phase, after a
            refiner that has it, and the fresh verification come on top); 0: no refinement, else at least the
            robust objective's ``min_budget`` (100 with the default ``robust``; a larger ``max_samples`` needs a
            larger budget given with it).
        mass_kg: the object's mass when the user knows it (weighed), kilograms; None: the world's default
            density times the reconstruction's volume (which the filled hidden side overestimates).
        friction: the object's sliding friction when known; None: the world's default material's.
        model_path: the learned model of ``network``, ``network-first`` and ``both`` (None: the one shipped for
            the world and the robust objective).
        network: the network's search around the labeller's candidates.
        top: grasps returned, best first; candidates are judged until this many are robust successes.
        seed: seed of the sensor noise, the uncertainty samples and the refiner.
        workers: threads for the simulated samples (None: one per core).
        robust: the robust objective's settings (target p, samples, verification).
        reconstruction: how the solid is made.
        decomposition: CoACD's settings for the solid.
    """

    method: str = "reconstruct"
    refiner: str = "cem"
    refiner_config: Any = None
    budget: int = 300
    top: int = 3
    seed: int = 0
    workers: int | None = None
    mass_kg: float | None = None
    friction: float | None = None
    model_path: Path | None = None
    network: NetworkSearchConfig = field(default_factory=NetworkSearchConfig)
    robust: RobustConfig = field(default_factory=RobustConfig)
    reconstruction: ReconstructionConfig = field(default_factory=ReconstructionConfig)
    decomposition: DecompositionConfig = RECONSTRUCTION_DECOMPOSITION

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.top < 1:
            raise ValueError(f"top must be at least 1, got {self.top}")
        if self.refiner not in REFINERS:
            raise ValueError(f"refiner must be one of {', '.join(REFINERS)}, got {self.refiner!r}")
        kind = REFINERS[self.refiner].config
        if self.refiner_config is not None and not isinstance(self.refiner_config, kind):
            given = type(self.refiner_config).__name__
            raise ValueError(f"refiner {self.refiner!r} takes a {kind.__name__}, got {given}")
        for name in ("mass_kg", "friction"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} {value:g}: must be a positive number")
        refusal = budget_refusal(make_objective("robust", self.robust), self.budget)
        if self.budget != 0 and refusal is not None:
            raise ValueError(f"{refusal}, or 0 for no refinement")


@dataclass(frozen=True)
class GraspPose:
    """A parallel-jaw grasp in one frame, metres.

    Attributes:
        centre_m: the fingertips' centre at the grasp: midway between the two pads' lower edges (their tips),
            where a tool centre point at the fingertips goes; the pads reach their height above it.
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
        p: its estimated robust success: successes / samples in simulation on the reconstruction (a refined
            grasp's: its fresh verification), or the network's predicted probability.
        ci: the Wilson 95 % interval of a simulated estimate (None for a prediction).
        samples: uncertainty samples simulated for ``p`` (0 for a prediction).
        successes: how many of them held (None for a prediction).
        success: whether the estimate's sequential test decided a robust success (``p ≥ p*``; a refined grasp's
            verification), None for a prediction.
        judged_by: what ``p`` came from.
        source: where the grasp came from (``candidate N`` of the labeller, ``refined by NAME from candidate N``,
            ``network search from candidate N``).
    """

    rect: GraspRect
    camera: GraspPose
    robot: GraspPose | None
    p: float
    ci: tuple[float, float] | None
    samples: int
    successes: int | None
    success: bool | None
    judged_by: str
    source: str

    @staticmethod
    def simulated(rect: GraspRect, camera: GraspPose, robot: GraspPose | None, estimate: RobustEstimate, source: str):
        """A grasp judged by a robust estimate in simulation on the reconstruction."""
        judged = "simulation on the reconstruction"
        return PlannedGrasp(
            rect,
            camera,
            robot,
            estimate.p,
            estimate.ci,
            estimate.samples,
            estimate.successes,
            estimate.success,
            judged,
            source,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``rect`` (pixels, degrees), ``camera`` and ``robot`` poses, ``p`` with ``ci``,
        ``samples``, ``successes`` and ``success``, ``judged_by`` and ``source``."""
        return {
            "rect": [round(v, 2) for v in self.rect.as_tuple()],
            "camera": self.camera.to_dict(),
            "robot": None if self.robot is None else self.robot.to_dict(),
            "p": round(self.p, 4),
            "ci": None if self.ci is None else [round(v, 4) for v in self.ci],
            "samples": self.samples,
            "successes": self.successes,
            "success": self.success,
            "judged_by": self.judged_by,
            "source": self.source,
        }


@dataclass(frozen=True)
class Plan:
    """Ranked grasps for one capture.

    Attributes:
        method: the method asked for (a name of :data:`METHODS`); each grasp's ``judged_by`` says what judged it.
        world: the world they were judged in.
        grasps: best first (robust successes first, then by p).
        candidates: the labeller's candidates on the image it ran on: the reconstruction's overhead image under
            ``reconstruct`` (and ``network-first`` where it fell back to it), the capture under ``network``,
            ``network-first`` and ``both``; a grasp's ``source`` numbers them.
        reconstruction: the solid's figures (None for ``network``): ``height_m``, ``footprint_cm2``,
            ``volume_cm3``, ``mass_kg``, ``friction``, ``given`` (which of those two the user gave; the others are
            assumed), ``pieces``, ``mesh`` (its file).
        assumptions: what the judgement cannot know.
        seconds: wall time per stage.
        fallback: under ``network-first``, why the network could not judge the capture, which the reconstruction
            then did (None: the network did, or another method was asked for).
        refinement: the refinement of the best candidate, where one ran: ``refiner``, ``settings`` (every setting
            it ran with), ``trials_used`` (uncertainty samples of its search), ``centre_trials_used`` (of the
            objective's finish), ``verified_success``; None where none ran.
    """

    method: str
    world: str
    grasps: tuple[PlannedGrasp, ...]
    candidates: int
    reconstruction: dict[str, Any] | None
    assumptions: tuple[str, ...] = tuple(ASSUMPTIONS.values())
    seconds: dict[str, float] = field(default_factory=dict)
    fallback: str | None = None
    refinement: dict[str, Any] | None = None

    @property
    def labelled_reconstruction(self) -> bool:
        """Whether :attr:`candidates` were found on the reconstruction's overhead image (else on the capture)."""
        return self.method == "reconstruct" or self.fallback is not None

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
            "fallback": self.fallback,
            "refinement": self.refinement,
        }


def _rank(estimate: RobustEstimate) -> tuple[bool, float, float]:
    """How a plan orders its grasps: robust successes first, then by p, then by mean score."""
    return estimate.success, estimate.p, estimate.score


def assumptions(config: PlanConfig) -> tuple[str, ...]:
    """What a reconstruction's judgement assumes: the hidden side always, the mass and friction unless given."""
    given = {"mass_kg": config.mass_kg is not None, "friction": config.friction is not None}
    return tuple(text for name, text in ASSUMPTIONS.items() if not given.get(name, False))


def _tuple(vector: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(v) for v in vector)  # type: ignore[return-value]


def sim_from_table(sim: Engine) -> np.ndarray:
    """4×4 transform of the reconstruction's table frame (its body frame) into the simulation's world: the
    solid's resting pose (quaternion w, x, y, z), metres."""
    transform = trimesh.transformations.quaternion_matrix(sim.settle.quaternion)
    transform[:3, 3] = sim.settle.position
    return transform


def capture_pose(world: WorldGrasp, sim: Engine, reconstruction: Reconstruction) -> GraspPose:
    """A grasp executed on the reconstruction in ``sim`` as a pose in the capture's camera frame: through the
    object's resting pose in the simulation (its body frame is the reconstruction's table frame) and the table
    frame's place in the camera."""
    in_sim = GraspPose(world.position, (0.0, 0.0, -1.0), (math.cos(world.yaw), math.sin(world.yaw), 0.0), world.opening)
    return in_sim.transformed(reconstruction.camera_from_table @ np.linalg.inv(sim_from_table(sim)))


def capture_rect(pose: GraspPose, capture: Capture, lift_m: float = 0.0) -> GraspRect:
    """The rectangle a camera-frame grasp draws in the capture, at the surface its jaws close on, ``lift_m``
    metres above the fingertips against the approach (as the image→world mapping has it: the fingertips go
    ``grasp_depth`` below the surface under the jaws): that point projected, the jaws' tips at that height
    projected for the angle and the opening in pixels."""
    camera = capture.camera

    def project(point: np.ndarray) -> np.ndarray:
        return np.array([camera.fx * point[0] / point[2] + camera.cx, camera.fy * point[1] / point[2] + camera.cy])

    axis = np.asarray(pose.closing_axis)
    centre = np.asarray(pose.centre_m) - lift_m * np.asarray(pose.approach)
    tips = [project(centre + sign * pose.opening_m / 2 * axis) for sign in (-1.0, 1.0)]
    u, v = project(centre)
    du, dv = tips[1] - tips[0]
    theta = math.degrees(math.atan2(-dv, du))  # counter-clockwise on screen: image rows grow downwards
    theta = (theta + 90.0) % 180.0 - 90.0  # a parallel-jaw grasp is the same turned by 180°
    return GraspRect(float(u), float(v), theta, float(math.hypot(du, dv)))


def write_object(reconstruction: Reconstruction, config: PlanConfig, cache_dir: Path | None = None) -> Path:
    """The solid as a mesh file, with a material table beside it for what the user knows (``mass_kg``,
    ``friction``), in a folder named by the height map and that material, so that a repeated capture reuses its
    decomposition; returns the mesh's path, an object specification every command accepts."""
    known = {k: v for k, v in (("mass_kg", config.mass_kg), ("friction", config.friction)) if v is not None}
    key = np.round(reconstruction.heights, 5).tobytes() + repr(sorted(known.items())).encode()
    folder = (cache_dir or default_cache_dir()) / "captures" / hashlib.sha256(key).hexdigest()[:16]
    if known:
        lines = "".join(f"{name} = {value!r}\n" for name, value in known.items())
        _write_atomically(folder / "materials.toml", ('["object.obj"]  # given to grasprefine plan\n' + lines).encode())
    path = folder / "object.obj"
    if not path.is_file():  # the same capture and material again: the same solid, already there
        _write_atomically(path, reconstruction.mesh.export(file_type="obj").encode())
    return path


def _write_atomically(path: Path, content: bytes) -> None:
    """Write ``content`` under a temporary name, then rename it: a reader (another plan of the same capture)
    never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
    temporary.write_bytes(content)
    temporary.replace(path)


@dataclass(frozen=True)
class PlanInputs:
    """What a method of :data:`METHODS` plans from.

    Attributes:
        capture: the depth capture.
        config: the planner's settings.
        sim_config: the world and gripper the grasps are for.
        extrinsics: the 4×4 camera-to-robot transform, metres (None: no robot frame).
        labeler: the labeller's settings.
        say: where progress lines go.
        cache_dir: where reconstructions and decompositions are kept (None: the default cache).
    """

    capture: Capture
    config: PlanConfig
    sim_config: SimConfig
    extrinsics: np.ndarray | None
    labeler: LabelerConfig
    say: Callable[[str], None]
    cache_dir: Path | None


def plan_capture(
    capture: Capture,
    config: PlanConfig | None = None,
    sim_config: SimConfig | None = None,
    extrinsics: np.ndarray | None = None,
    labeler: LabelerConfig | None = None,
    progress: Callable[[str], None] | None = None,
    cache_dir: Path | None = None,
) -> Plan:
    """Plan ``capture`` with the method ``config.method`` (:data:`METHODS`) in the world and with the gripper of
    ``sim_config`` (default: the realistic world, the default gripper); ``extrinsics`` is the 4×4
    camera-to-robot transform, metres.

    Raises:
        CaptureError: no object stands above the table in the capture (or the method cannot use the view).
        PlanError: nothing to plan: the object exceeds the gripper, the labeller finds no candidate, no model.
    """
    config = config or PlanConfig()
    inputs = PlanInputs(
        capture,
        config,
        sim_config or SimConfig(world=COMMAND_WORLD),
        extrinsics,
        labeler or LabelerConfig(),
        progress or (lambda _: None),
        cache_dir,
    )
    return METHODS[config.method].plan(inputs)


@dataclass(frozen=True)
class Reconstructed:
    """A capture's reconstruction settled in its world, ready for grasp trials.

    Attributes:
        reconstruction: the solid and where it stands in the capture.
        sim: the engine holding it, dropped as seen.
        path: its mesh file.
    """

    reconstruction: Reconstruction
    sim: Engine
    path: Path


def reconstructed(
    inputs: PlanInputs, seconds: dict[str, float], segmentation: Segmentation | None = None
) -> Reconstructed:
    """The capture's solid, written, decomposed and settled in the world of ``inputs`` (stage times added to
    ``seconds``; ``segmentation``: the capture's, where already made).

    Raises:
        CaptureError: no object stands above the table.
        PlanError: the solid cannot be simulated, or it exceeds the gripper.
    """
    config = inputs.config
    began = time.perf_counter()
    inputs.say("reconstructing the object from the capture")
    rec = reconstruct(inputs.capture, inputs.labeler, config.reconstruction, segmentation)
    path = write_object(rec, config, inputs.cache_dir)
    seconds["reconstruct"] = time.perf_counter() - began
    began = time.perf_counter()
    base = inputs.sim_config
    sim_config = replace(base, scene=replace(base.scene, drop_pose="as_loaded"))  # it must rest as it was seen
    objects = ObjectConfig(
        materials=sim_config.settings.materials, decomposition=config.decomposition, cache_dir=inputs.cache_dir
    )
    try:
        sim = make_engine(str(path), sim_config, objects)
    except GraspRefineError as error:
        raise PlanError(f"the reconstruction cannot be simulated: {error}") from error
    if sim.exceeds_gripper:
        raise PlanError(
            f"the object is {sim.min_width_m * 1000:.0f} mm wide in every direction, wider than the gripper's "
            f"{sim_config.gripper.max_opening * 1000:.0f} mm"
        )
    seconds["setup"] = time.perf_counter() - began
    return Reconstructed(rec, sim, path)


def judge_on_reconstruction(
    inputs: PlanInputs,
    solid: Reconstructed,
    proposals: list[tuple[GraspRect, str]],
    candidates: int,
    seconds: dict[str, float],
) -> Plan:
    """Judge ``proposals`` (rectangles in the solid's overhead image, with where each came from) by robust
    estimates in their order until ``top`` are robust successes, refine the best when none is, and hand the
    best ``top`` back in the capture's frames; ``candidates``: the labeller's candidates they came from."""
    config, sim, rec = inputs.config, solid.sim, solid.reconstruction
    objective = make_objective("robust", config.robust)
    inputs.say(f"judging up to {len(proposals)} grasps on the reconstruction")
    began = time.perf_counter()
    found: list[tuple[RobustEstimate, str]] = []
    for rect, source in proposals:
        found.append((estimate_robust(sim, rect, config.robust, config.seed, workers=config.workers), source))
        if sum(e.success for e, _ in found) >= config.top:
            break
    seconds["robust"] = time.perf_counter() - began
    found.sort(key=lambda pair: _rank(pair[0]), reverse=True)
    best, best_source = found[0]
    refinement = None
    if not best.success and config.budget > 0:
        inputs.say(f"refining {best_source} with {config.refiner} ({config.budget} samples at most)")
        began = time.perf_counter()
        session = RefinementSession(sim, best.rect, objective, seed=config.seed, budget=config.budget)
        refiner = make_refiner(config.refiner, config.refiner_config)
        result = run_refiner(refiner, session, seed=config.seed)
        seconds["refine"] = time.perf_counter() - began
        refinement = {
            "refiner": config.refiner,
            "settings": asdict(refiner.config),
            "trials_used": result.trials_used,
            "centre_trials_used": result.centre_trials_used,
            "verified_success": result.verified_success,
        }
        if result.verification is not None and result.best == result.start:  # nothing better found in the budget
            found[0] = (
                result.verification,
                f"{best_source}, verified on fresh samples ({config.refiner} found no better grasp)",
            )
        elif result.verification is not None:
            found.insert(0, (result.verification, f"refined by {config.refiner} from {best_source}"))
        found.sort(key=lambda pair: _rank(pair[0]), reverse=True)
    grasps = []
    for estimate, source in found[: config.top]:
        camera_pose = capture_pose(estimate.world, sim, rec)
        robot = None if inputs.extrinsics is None else camera_pose.transformed(inputs.extrinsics)
        lift = max(estimate.world.surface_height - estimate.world.position[2], 0.0)
        rect = capture_rect(camera_pose, inputs.capture, lift)
        grasps.append(PlannedGrasp.simulated(rect, camera_pose, robot, estimate, source))
    figures = {
        "height_m": round(rec.height_m, 4),
        "footprint_cm2": round(rec.footprint_m2 * 1e4, 2),
        "volume_cm3": round(float(rec.mesh.volume) * 1e6, 2),
        "mass_kg": round(sim.object.mass_kg, 4),
        "friction": round(sim.object_material.friction, 3),
        "given": sorted(k for k in ("mass_kg", "friction") if getattr(config, k) is not None),
        "pieces": len(sim.object.pieces),
        "mesh": str(solid.path),
    }
    world = inputs.sim_config.world
    return Plan(
        config.method,
        world,
        tuple(grasps),
        candidates,
        figures,
        assumptions(config),
        seconds,
        refinement=refinement,
    )


def plan_with_reconstruction(inputs: PlanInputs) -> Plan:
    """``reconstruct`` (module docstring): the labeller's candidates on the solid's own overhead image.

    Raises:
        CaptureError: no object stands above the table.
        PlanError: the solid cannot be simulated, exceeds the gripper, or has no candidate.
    """
    started, seconds = time.perf_counter(), {}
    solid = reconstructed(inputs, seconds)
    labels = label_simulator_image(solid.sim, inputs.labeler, seed=inputs.config.seed)
    if not labels.candidates:
        raise PlanError(f"the labeller finds no candidate on the reconstruction ({labels.reason})")
    proposals = [(c.rect, f"candidate {i}") for i, c in enumerate(labels.candidates)]
    plan = judge_on_reconstruction(inputs, solid, proposals, len(labels.candidates), seconds)
    seconds["total"] = time.perf_counter() - started
    return plan


def plan_with_both(inputs: PlanInputs) -> Plan:
    """``both``: the network's best proposals on the capture (:func:`network_proposals`), mapped onto the
    reconstruction and judged there by robust estimates in the network's order.

    Raises:
        CaptureError, PlanError: as :func:`plan_with_network` and :func:`plan_with_reconstruction`.
    """
    started, seconds = time.perf_counter(), {}
    proposed = network_proposals(inputs, inputs.config.network.verified)
    seconds["network"] = time.perf_counter() - started
    solid = reconstructed(inputs, seconds, proposed.segmentation)
    proposals = [(sim_rect(grasp.camera, solid, lift), grasp.source) for grasp, lift in proposed.grasps]
    plan = judge_on_reconstruction(inputs, solid, proposals, proposed.candidates, seconds)
    seconds["total"] = time.perf_counter() - started
    return plan


def sim_rect(pose: GraspPose, solid: Reconstructed, lift_m: float) -> GraspRect:
    """A camera-frame grasp as a rectangle of the reconstruction's overhead image in the simulation: through the
    table frame and the solid's resting pose; drawn at the surface ``lift_m`` above the fingertips."""
    sim, rec = solid.sim, solid.reconstruction
    in_sim = pose.transformed(sim_from_table(sim) @ np.linalg.inv(rec.camera_from_table))
    surface = np.asarray(in_sim.centre_m) - lift_m * np.asarray(in_sim.approach)
    u, v, depth = world_to_pixel(sim.camera, surface)
    theta = math.degrees(math.atan2(in_sim.closing_axis[1], in_sim.closing_axis[0]))
    return GraspRect(u, v, (theta + 90.0) % 180.0 - 90.0, in_sim.opening_m * sim.camera.fx / depth)


def network_model(config: PlanConfig, world: str) -> SavedModel:
    """The model ``network`` judges by: ``model_path``, else the one shipped for ``world`` and the robust
    objective (a warning when a model learned another objective or other physics).

    Raises:
        PlanError: none is given and none ships for ``world``.
    """
    from grasprefine.agents.learned import check_objective
    from grasprefine.learning.model import shared_model, shipped_model_path

    path = config.model_path or shipped_model_path(world, "robust")
    if path is None:
        raise NetworkUnavailableError(
            f"no learned model of robust success ships for the {world} world yet",
            f"give one (plan --model FILE; train it: python benchmarks/train_default.py --world {world} --objective "
            "robust --data DIR --out DIR), or use the reconstruct method",
        )
    model = shared_model(path)
    check_objective(model.objective, "robust")
    return model


class NetworkProposals(NamedTuple):
    """What :func:`network_proposals` found on a capture.

    Attributes:
        grasps: the network's best distinct grasps, best first, each with the height of the surface its jaws
            close on above its fingertips, metres.
        segmentation: the capture's.
        candidates: the labeller's candidates on the capture that the search started from.
    """

    grasps: list[tuple[PlannedGrasp, float]]
    segmentation: Segmentation
    candidates: int


def network_proposals(inputs: PlanInputs, count: int) -> NetworkProposals:
    """The network's ``count`` best distinct grasps on the capture (:mod:`.network`), with the capture's
    segmentation and the labeller's candidates they came from.

    Raises:
        CaptureError: no object stands above the table in the capture; NotOverheadError: it is not seen from above.
        NetworkUnavailableError: no model for the world, or the labeller finds no candidate on the capture.
    """
    from grasprefine.agents.learned import check_physics
    from grasprefine.labeling.labeler import label_image

    capture, config, sim_config = inputs.capture, inputs.config, inputs.sim_config
    model = network_model(config, sim_config.world)
    check_physics(model.settings_digest, sim_config.digest)
    segmentation = segment_object(capture.depth_m, capture.camera, inputs.labeler)
    if not segmentation.mask.any():
        raise CaptureError(capture.source or Path("capture"), "no object stands above the table plane")
    check_overhead(capture, segmentation.plane)
    gripper = sim_config.gripper
    labels = label_image(
        capture.depth_m, capture.camera, gripper.max_opening, gripper.pad_size, inputs.labeler, segmentation
    )
    if not labels.candidates:
        raise NetworkUnavailableError(f"the labeller finds no candidate on the capture ({labels.reason})")
    rng = np.random.default_rng(config.seed)
    found = network_search(capture, segmentation.plane, labels.candidates, model, count, config.network, rng)
    judged = f"network ({config.model_path or 'shipped'}; trained in the {model.world} world for {model.objective})"
    grasps = []
    for rect, probability, origin in found:
        centre, approach, axis, opening, lift = rect_pose(rect, capture, segmentation, sim_config.trial, gripper)
        camera_pose = GraspPose(_tuple(centre), _tuple(approach), _tuple(axis), opening)
        robot = None if inputs.extrinsics is None else camera_pose.transformed(inputs.extrinsics)
        source = f"network search from candidate {origin}"
        grasps.append((PlannedGrasp(rect, camera_pose, robot, probability, None, 0, None, None, judged, source), lift))
    return NetworkProposals(grasps, segmentation, len(labels.candidates))


def plan_with_network(inputs: PlanInputs) -> Plan:
    """``network``: the network as the only judge (:mod:`.network`); no simulation.

    Raises:
        CaptureError, PlanError: as :func:`network_proposals`.
    """
    started = time.perf_counter()
    proposed = network_proposals(inputs, inputs.config.top)
    grasps = tuple(grasp for grasp, _ in proposed.grasps)
    seconds = {"total": time.perf_counter() - started}
    assumed = ("p is the network's prediction from the capture's crop, not a simulated estimate",)
    config = inputs.config
    return Plan(config.method, inputs.sim_config.world, grasps, proposed.candidates, None, assumed, seconds)


def plan_network_first(inputs: PlanInputs) -> Plan:
    """``network-first``: :func:`plan_with_network`, and :func:`plan_with_reconstruction` for a capture the
    network cannot judge (the plan's ``fallback`` says why; the network's attempt is timed as
    ``seconds["network"]``).

    Raises:
        CaptureError, PlanError: as :func:`plan_with_reconstruction` where the network could not plan.
    """
    started = time.perf_counter()
    try:
        return plan_with_network(inputs)
    except (NetworkUnavailableError, NotOverheadError) as error:
        reason = error.problem
    attempt = time.perf_counter() - started
    inputs.say(f"the network cannot judge this capture ({reason}); reconstructing it instead")
    plan = plan_with_reconstruction(inputs)
    seconds = {"network": attempt, **plan.seconds}
    seconds["total"] += attempt
    return replace(plan, seconds=seconds, fallback=reason)


@dataclass(frozen=True)
class PlanMethod:
    """One way of judging grasps: what it means, the function that plans with it, and what it uses.

    Attributes:
        uses_model: whether it judges or proposes by the learned model (``model_path``).
        simulates: whether it judges grasps in simulation, on the reconstruction (and may refine one there): what
            ``refiner``, ``refiner_config``, ``budget``, ``mass_kg``, ``friction`` and the grip force act on.
    """

    description: str
    plan: Callable[[PlanInputs], Plan]
    uses_model: bool
    simulates: bool


METHODS: dict[str, PlanMethod] = {
    "reconstruct": PlanMethod(
        "a 2.5D model of the object from the capture, robust refinement in simulation on it",
        plan_with_reconstruction,
        uses_model=False,
        simulates=True,
    ),
    "network": PlanMethod(
        "the learned model of the world's robust success on crops of the capture, no simulation",
        plan_with_network,
        uses_model=True,
        simulates=False,
    ),
    "network-first": PlanMethod(
        "network, and reconstruct for a capture the network cannot judge (no model, no candidate, tilted view)",
        plan_network_first,
        uses_model=True,
        simulates=True,
    ),
    "both": PlanMethod(
        "the network's best proposals, judged by robust estimates on the reconstruction",
        plan_with_both,
        uses_model=True,
        simulates=True,
    ),
}
"""The ways ``plan`` judges a grasp: the one registry a new method is added to."""


def unused_simulation_refusal(method: str, given: list[str], method_named: str = "method") -> str | None:
    """Why the simulation settings ``given`` (as the caller names them: ``--budget``, ``mass_kg``) would go
    unused under ``method`` (a name of :data:`METHODS`), one line naming the first, or None where it simulates
    or none is given; ``method_named`` is how the caller names the method's own setting (``--method``)."""
    if not given or METHODS[method].simulates:
        return None
    simulating = ", ".join(name for name, entry in METHODS.items() if entry.simulates)
    return f"{given[0]}: {method_named} {method} simulates nothing (these do: {simulating})"
