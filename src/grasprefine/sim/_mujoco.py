"""The one place MuJoCo is imported, after choosing its OpenGL backend.

MuJoCo reads ``MUJOCO_GL`` when it is first imported: headless EGL by default (Mesa's software renderer works
without a GPU); set ``MUJOCO_GL=osmesa`` before starting Python to use OSMesa instead.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

__all__ = ["mujoco"]
