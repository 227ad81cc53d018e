"""Helpers shared by the tests: rectangles from world points, and the optional Dex-Net meshes."""

from __future__ import annotations

from pathlib import Path

from grasprefine.geometry import world_to_pixel
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect

DEXNET_KIT = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "dexnet_kit"


def rect_at(sim: GraspSimulator, x: float, y: float, theta: float, opening_m: float) -> GraspRect:
    """The rectangle whose centre images world point (x, y) on the object's top, with ``opening_m`` metres."""
    top = sim.camera.position[2] - float(sim.image.depth[sim.image.mask].min())
    u, v, depth = world_to_pixel(sim.camera, [x, y, top])
    return GraspRect(u, v, theta, opening_m * sim.camera.fx / depth)


def dexnet_meshes() -> list[Path]:
    """The Dex-Net KIT meshes beside the project, smallest files first (empty when absent)."""
    if not DEXNET_KIT.is_dir():
        return []
    return sorted(DEXNET_KIT.glob("*.obj"), key=lambda p: p.stat().st_size)
