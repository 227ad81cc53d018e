"""MuJoCo grasp simulation: scene building, rendering and grasp trials."""

from grasprefine.sim.config import (
    CameraConfig,
    GripperConfig,
    PhysicsConfig,
    SceneConfig,
    SimConfig,
    TrialConfig,
)
from grasprefine.sim.simulator import GraspSimulator, ObjectExcludedError

__all__ = [
    "CameraConfig",
    "GraspSimulator",
    "GripperConfig",
    "ObjectExcludedError",
    "PhysicsConfig",
    "SceneConfig",
    "SimConfig",
    "TrialConfig",
]
