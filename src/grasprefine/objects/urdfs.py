"""The procedural objects of ``pybullet_data/random_urdfs`` (shipped in the PyPI ``pybullet`` wheel).

Each ``.obj`` is already split into convex pieces (``o convex_K`` groups); the URDF gives the mesh scale, the
mass and the colour. Its inertia (1, 1, 1) is meaningless and ignored: inertia follows from the geometry.
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

URDF_COUNT = 1000
"""Objects 000 … 999."""


@dataclass(frozen=True)
class UrdfObject:
    """What a random-URDF object provides.

    Attributes:
        pieces: convex pieces' vertices, metres (scale applied).
        mass: kilograms, from the URDF.
        rgba: colour from the URDF's material.
    """

    pieces: list[np.ndarray]
    mass: float
    rgba: tuple[float, float, float, float]


def urdfs_root() -> Path:
    """Folder holding ``000/`` … ``999/``, inside the installed ``pybullet_data`` package."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("pybullet_data is not installed (pip install pybullet)")
    return Path(spec.origin).parent / "random_urdfs"


def urdf_dir(index: int) -> Path:
    """Folder of object ``index``."""
    return urdfs_root() / f"{index:03d}"


def read_urdf_object(index: int) -> UrdfObject:
    """Read object ``index``: its URDF's scale, mass and colour, and the convex pieces of its mesh."""
    folder = urdf_dir(index)
    root = ET.parse(folder / f"{index:03d}.urdf").getroot()
    mesh = root.find("./link/collision/geometry/mesh")
    if mesh is None:
        raise ValueError("URDF has no collision mesh")
    scale = np.array([float(s) for s in mesh.get("scale", "1 1 1").split()])
    mass = float(root.find("./link/inertial/mass").get("value"))
    color = root.find("./link/visual/material/color")
    rgba = tuple(float(c) for c in color.get("rgba").split()) if color is not None else (0.5, 0.5, 0.5, 1.0)
    pieces = [p * scale for p in read_obj_pieces(folder / mesh.get("filename"))]
    return UrdfObject(pieces, mass, rgba)


def read_obj_pieces(path: Path) -> list[np.ndarray]:
    """Vertices of each ``o``/``g`` group of an OBJ file, as (n, 3) arrays in the file's units."""
    pieces: list[list[list[float]]] = []
    for line in path.read_text().splitlines():
        if line.startswith(("o ", "g ")) or (line.startswith("v ") and not pieces):
            pieces.append([])
        if line.startswith("v "):
            pieces[-1].append([float(x) for x in line.split()[1:4]])
    return [np.array(p, dtype=float) for p in pieces if p]
