"""Grippers a robot carries, by name: one module per gripper, one entry in :data:`GRIPPERS`."""

from grasprefine.grippers.base import Gripper, GripperConfig, check_grip_force
from grasprefine.grippers.rg2 import RG2
from grasprefine.grippers.robotiq_2f85 import ROBOTIQ_2F85

GRIPPERS: dict[str, Gripper] = {gripper.name: gripper for gripper in (RG2, ROBOTIQ_2F85)}
"""Every gripper, by name."""


def get_gripper(config: GripperConfig) -> Gripper:
    """The gripper ``config.model`` names, its grip force checked against its datasheet range.

    Raises:
        ValueError: no gripper of that name, or a grip force outside its range, naming the setting first
            (``model 'x': …``, ``grip_force 50: …``).
    """
    if config.model not in GRIPPERS:
        raise ValueError(f"model {config.model!r}: choose one of {', '.join(map(repr, GRIPPERS))}")
    gripper = GRIPPERS[config.model]
    check_grip_force(gripper, config)
    return gripper


__all__ = ["GRIPPERS", "Gripper", "GripperConfig", "get_gripper"]
