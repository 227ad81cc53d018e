"""What the rest of grasprefine asks of a physics engine: one settled object, its overhead image, and trials.

:class:`Engine` is what every caller is typed to (refinement sessions, candidate evaluation, the objectives, the
env, the dataset builder, plots, the fidelity checks). An engine module subclasses it: it settles the object,
renders :attr:`Engine.image`, measures the narrowest width and implements :meth:`Engine.execute` (and
:meth:`Engine.execute_batch` when it runs trials in parallel); the sensed depth image, the image-to-world
mapping, the seeded N-trial evaluation of grasps and the too-wide check follow, the same for every engine.
:data:`grasprefine.sim.engines.ENGINES` names every engine.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasprefine.objects import Material, ObjectModel, object_seed
from grasprefine.sensing import apply_depth_sensor
from grasprefine.sim.camera import OverheadImage
from grasprefine.sim.config import SimConfig
from grasprefine.sim.mapping import image_to_world
from grasprefine.sim.trial import TRIALS, Perturbation
from grasprefine.types import CameraModel, GraspRect, GraspRefineError, GraspResult, TrialResult, WorldGrasp

Trial = tuple[WorldGrasp, Perturbation]
"""One trial to run: the world grasp and the perturbation it meets."""


class ObjectExcludedError(GraspRefineError):
    """The object is wider than the gripper's maximum opening in every direction."""

    def __init__(self, name: str, min_width_m: float, max_opening_m: float) -> None:
        super().__init__(
            f"object {name!r} excluded: exceeds gripper opening (narrowest width {min_width_m * 1000:.1f} mm "
            f"> {max_opening_m * 1000:.0f} mm)"
        )
        self.min_width_m = min_width_m
        self.max_opening_m = max_opening_m


@dataclass(frozen=True)
class SettleReport:
    """How the object came to rest.

    Attributes:
        time_s: simulated settling time, seconds.
        position: resting position of the object's body origin, metres.
        quaternion: resting orientation (w, x, y, z).
    """

    time_s: float
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


class Engine(ABC):
    """One object settled on the table in one physics engine, imaged from above, ready for grasp trials.

    An engine's constructor ``(obj, config, object_config)`` loads and settles the object and sets
    :attr:`config`, :attr:`object`, :attr:`settle`, :attr:`image`, :attr:`camera` and ``_min_width``
    (metres); it implements :meth:`execute`, and :meth:`execute_batch` where it can run trials in parallel.
    Everything else here follows from those, the same for every engine.

    Attributes:
        config: the simulator settings (``config.engine`` names this engine).
        object: the object model.
        settle: how the object came to rest.
        image: the overhead view of the settled object (exact depth, ground-truth mask).
        camera: the camera model that maps its pixels to the world.
    """

    config: SimConfig
    object: ObjectModel
    settle: SettleReport
    image: OverheadImage
    camera: CameraModel
    _min_width: float

    @property
    def name(self) -> str:
        """The object's specification string."""
        return self.object.name

    @property
    def min_width_m(self) -> float:
        """Narrowest width of the object seen from above, metres."""
        return self._min_width

    @property
    def exceeds_gripper(self) -> bool:
        """True when no direction of the object fits the gripper's maximum opening."""
        return self._min_width > self.config.gripper.max_opening

    def sensed_depth(self, seed: int = 0) -> np.ndarray:
        """The depth image (H, W, metres, float32; NaN where missing) as the world's depth sensor reports it:
        what the labeller is to be given. :meth:`to_world` always uses the exact :attr:`image` depth.

        With the sensor off (``paper``) this is the exact depth itself. Otherwise the noise is drawn from a
        generator seeded by ``seed`` and the object's :func:`~grasprefine.objects.object_seed`, so the
        same object, world and seed give the same image in any process, folder and machine.
        """
        sensor = self.config.settings.sensor
        if not sensor.enabled:
            return self.image.depth
        sensed: dict[int, np.ndarray] = self.__dict__.setdefault("_sensed", {})
        if seed not in sensed:
            rng = np.random.default_rng(np.random.SeedSequence([seed, object_seed(self.name)]))
            sensed[seed] = apply_depth_sensor(self.image.depth, self.camera, sensor, rng)
        return sensed[seed]

    def to_world(self, rect: GraspRect) -> WorldGrasp:
        """Map an image rectangle to a world grasp through the camera model and the exact depth image
        (:func:`grasprefine.sim.mapping.image_to_world` of :attr:`image`).

        The grasp height is ``grasp_depth`` below the highest object point under the jaws' footprint (the
        rectangle ``w`` × pad width), never lower than ``table_clearance`` above the table; the opening is
        ``w`` converted at the depth of that surface and clipped to the gripper's maximum.
        """
        return image_to_world(
            rect, self.camera, self.image.depth, self.image.mask, self.config.trial, self.config.gripper
        )

    @abstractmethod
    def execute(self, grasp: WorldGrasp, perturbation: Perturbation) -> TrialResult:
        """One trial of ``grasp`` under ``perturbation``, from the settled object, judged."""

    def execute_batch(self, trials: Sequence[Trial], workers: int | None = None) -> list[TrialResult]:
        """Every trial, in the given order, spread over up to ``workers`` threads where the engine can (default:
        one per core); the results are those of running them one by one (here: one by one)."""
        return [self.execute(grasp, perturbation) for grasp, perturbation in trials]

    def evaluate(
        self, rect: GraspRect, trials: int = TRIALS, seed: int = 0, force: bool = False, first_trial: int = 0
    ) -> GraspResult:
        """``trials`` seeded trials of ``rect``; the grasp succeeds only if all succeed.

        Trials are numbered ``first_trial … first_trial + trials - 1``; trial ``i`` meets the perturbation
        drawn from ``(seed, i)``, so later numbers give fresh trials (e.g. to verify a refined grasp).

        Raises:
            ObjectExcludedError: the object exceeds the gripper's opening in every direction (unless ``force``).
        """
        return self.evaluate_many([rect], trials, seed, workers=1, force=force, first_trial=first_trial)[0]

    def evaluate_many(
        self,
        rects: Sequence[GraspRect],
        trials: int = TRIALS,
        seed: int = 0,
        workers: int | None = None,
        force: bool = False,
        first_trial: int = 0,
    ) -> list[GraspResult]:
        """:meth:`evaluate` for many rectangles, their trials run as one :meth:`execute_batch` over ``workers``
        threads; results are in the order of ``rects`` and identical to serial ones."""
        if trials < 1:
            raise ValueError(f"trials must be at least 1, got {trials}")
        if self.exceeds_gripper and not force:
            raise ObjectExcludedError(self.name, self._min_width, self.config.gripper.max_opening)
        worlds = [self.to_world(rect) for rect in rects]
        numbers = range(first_trial, first_trial + trials)
        batch = [(world, Perturbation.draw(self.config.trial, seed, t)) for world in worlds for t in numbers]
        done = iter(self.execute_batch(batch, workers))
        return [
            GraspResult(rect, world, tuple(dataclasses.replace(next(done), seed=seed) for _ in numbers))
            for rect, world in zip(rects, worlds, strict=True)
        ]

    @property
    def object_material(self) -> Material:
        """The object's mass and frictions as the engine uses them, each with its source (here: as loaded;
        engines that change them, e.g. under a uniform friction model, override this)."""
        return self.object.material

    def material_dict(self) -> dict[str, Any]:
        """:attr:`object_material` as a JSON-ready dict (``mass_kg``, frictions, ``sources``) with the world."""
        material = self.object_material
        return {
            "world": self.config.world,
            "mass_kg": material.mass_kg,
            "friction": material.friction,
            "spinning_friction": material.spinning_friction,
            "rolling_friction": material.rolling_friction,
            "sources": material.sources(),
        }

    def close(self) -> None:
        """Release what the engine holds (here: the sensed depth images; engines add their threads, clients)."""
        self.__dict__.pop("_sensed", None)
