"""The object model handed to the simulator: convex collision pieces, mass and colour, validated."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import QhullError

from grasprefine.types import ObjectError


@dataclass(frozen=True)
class ObjectLimits:
    """Sanity limits applied to every object before it reaches the simulator.

    Attributes:
        max_extent_m: largest allowed bounding-box side, metres (a mesh in millimetres is 1000× too big).
        min_extent_m: smallest allowed bounding-box side of the whole object, metres.
        min_piece_volume_m3: convex pieces smaller than this (slivers) are dropped, cubic metres.
        min_volume_m3: smallest allowed total volume, cubic metres; below it the mesh is degenerate.
    """

    max_extent_m: float = 0.5
    min_extent_m: float = 0.002
    min_piece_volume_m3: float = 1e-9
    min_volume_m3: float = 1e-7


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties of an object, in its mesh frame.

    Attributes:
        mass: kilograms.
        com: centre of mass, metres.
        inertia: 3×3 inertia tensor about the centre of mass, kg·m².
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class ObjectModel:
    """A rigid object made of convex pieces.

    Attributes:
        name: the specification string it was loaded from.
        pieces: vertex arrays (n_i, 3) in metres, one per convex piece; MuJoCo collides each as its hull.
        mass: kilograms; the inertia follows from the pieces' geometry at uniform density.
        rgba: display colour.
    """

    name: str
    pieces: tuple[np.ndarray, ...]
    mass: float
    rgba: tuple[float, float, float, float] = (0.85, 0.35, 0.15, 1.0)
    hulls: tuple[trimesh.Trimesh, ...] = field(default=(), repr=False, compare=False)

    @property
    def vertices(self) -> np.ndarray:
        """All vertices of all pieces, (n, 3) metres."""
        return np.concatenate(self.pieces, axis=0)

    def extent(self) -> np.ndarray:
        """Axis-aligned bounding-box sides, metres."""
        v = self.vertices
        return v.max(axis=0) - v.min(axis=0)

    def mass_properties(self) -> MassProperties:
        """Mass, centre of mass and inertia of the union of pieces at uniform density (overlaps counted twice)."""
        volumes = np.array([h.volume for h in self.hulls])
        density = self.mass / volumes.sum()
        com = sum(h.volume * h.center_mass for h in self.hulls) / volumes.sum()
        inertia = np.zeros((3, 3))
        for hull, volume in zip(self.hulls, volumes, strict=True):
            offset = hull.center_mass - com
            parallel = np.dot(offset, offset) * np.eye(3) - np.outer(offset, offset)
            inertia += density * (hull.moment_inertia + volume * parallel)
        return MassProperties(self.mass, com, inertia)


def build_object(
    name: str,
    pieces: list[np.ndarray],
    mass: float,
    limits: ObjectLimits,
    rgba: tuple[float, float, float, float] | None = None,
) -> ObjectModel:
    """Validate convex pieces and assemble an :class:`ObjectModel`.

    Raises:
        ObjectError: non-finite vertices, no usable piece, a size outside ``limits``, or zero volume.
    """
    if not pieces:
        raise ObjectError(name, "contains no geometry")
    if not np.isfinite(mass) or mass <= 0:
        raise ObjectError(name, f"mass must be a positive number of kilograms, got {mass}")
    arrays = [np.asarray(p, dtype=float).reshape(-1, 3) for p in pieces]
    bad = sum(int(not np.isfinite(a).all()) for a in arrays)
    if bad:
        raise ObjectError(name, f"{bad} of {len(arrays)} pieces have non-finite (NaN or inf) vertices")
    extent = np.ptp(np.concatenate(arrays), axis=0)
    if extent.max() > limits.max_extent_m:
        raise ObjectError(
            name,
            f"is {extent.max():.3g} m across, above the {limits.max_extent_m} m limit (is it in metres?)",
        )
    kept, hulls = [], []
    for array in arrays:
        hull = _convex_hull(array)
        if hull is not None and hull.volume >= limits.min_piece_volume_m3:
            kept.append(array)
            hulls.append(hull)
    total = sum(h.volume for h in hulls)
    if not kept or total < limits.min_volume_m3 or extent.min() < limits.min_extent_m:
        raise ObjectError(
            name,
            f"is degenerate: volume {total:.3g} m³, bounding box {np.round(extent, 5).tolist()} m",
        )
    kwargs = {} if rgba is None else {"rgba": rgba}
    return ObjectModel(name, tuple(kept), float(mass), hulls=tuple(hulls), **kwargs)


def _convex_hull(vertices: np.ndarray) -> trimesh.Trimesh | None:
    """Convex hull of a point set, or None when the points span no volume."""
    if len(vertices) < 4:
        return None
    with np.errstate(invalid="ignore", divide="ignore"):  # a flat hull has zero volume and no centroid
        try:
            hull = trimesh.convex.convex_hull(vertices)
        except (QhullError, ValueError):
            return None
        return hull if hull.volume > 0 else None
