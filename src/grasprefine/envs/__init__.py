"""Gymnasium environments; importing this package registers ``grasprefine/GraspRefine-v0``."""

import gymnasium as gym

from grasprefine.envs.grasp_refine import DEFAULT_OBJECT, DEFAULT_START, EnvConfig, GraspRefineEnv

ENV_ID = "grasprefine/GraspRefine-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="grasprefine.envs.grasp_refine:GraspRefineEnv", max_episode_steps=120)

__all__ = ["DEFAULT_OBJECT", "DEFAULT_START", "ENV_ID", "EnvConfig", "GraspRefineEnv"]
