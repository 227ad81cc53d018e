"""MuJoCo grasp simulation: scene building, rendering and grasp trials."""

from grasprefine.sim.config import (
    CameraConfig,
    GripperConfig,
    PhysicsConfig,
    RobustnessConfig,
    SceneConfig,
    SimConfig,
    TrialConfig,
)
from grasprefine.sim.grasp import Perturbation
from grasprefine.sim.simulator import GraspSimulator, ObjectExcludedError

__all__ = [
    "CameraConfig",
    "GraspSimulator",
    "GripperConfig",
    "ObjectExcludedError",
    "Perturbation",
    "PhysicsConfig",
    "RobustnessConfig",
    "SceneConfig",
    "SimConfig",
    "TrialConfig",
]
