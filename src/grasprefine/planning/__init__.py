"""Planning grasps from a camera capture alone: the learned model on the capture, or a 2.5D model of the object
judged in simulation."""

from grasprefine.planning.plan import (
    METHODS,
    GraspPose,
    Plan,
    PlanConfig,
    PlanError,
    PlannedGrasp,
    plan_capture,
    unused_simulation_refusal,
)
from grasprefine.planning.reconstruct import ASSUMPTIONS, Reconstruction, ReconstructionConfig, reconstruct

__all__ = [
    "ASSUMPTIONS",
    "METHODS",
    "GraspPose",
    "Plan",
    "PlanConfig",
    "PlanError",
    "PlannedGrasp",
    "Reconstruction",
    "ReconstructionConfig",
    "plan_capture",
    "reconstruct",
    "unused_simulation_refusal",
]
