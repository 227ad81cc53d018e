"""grasprefine: iterative grasp pose refinement with a geometric labeller, MuJoCo trials and RL refiners."""

from grasprefine.types import (
    CameraModel,
    GraspRect,
    GraspRefineError,
    GraspResult,
    ObjectError,
    Outcome,
    SimulationError,
    TrialResult,
    WorldGrasp,
)

__version__ = "0.1.0"

__all__ = [
    "CameraModel",
    "GraspRect",
    "GraspRefineError",
    "GraspResult",
    "ObjectError",
    "Outcome",
    "SimulationError",
    "TrialResult",
    "WorldGrasp",
    "__version__",
]
