"""Object specification strings, accepted everywhere (CLI and Python).

* ``urdfs:N``: object N (0–999) of ``pybullet_data/random_urdfs``, its own convex pieces, URDF scale and mass;
* ``box:LxWxH``: a box with sides L, W, H metres (L along x, W along y, H up);
* ``cylinder:RxH``: an upright cylinder of radius R and height H metres;
* any path to a ``.obj``/``.stl``/``.ply`` mesh in metres, decomposed into convex pieces with CoACD.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grasprefine.objects.meshfile import DecompositionConfig, decompose_cached, load_mesh
from grasprefine.objects.model import ObjectLimits, ObjectModel, build_object
from grasprefine.objects.primitives import box_vertices, cylinder_vertices
from grasprefine.objects.urdfs import URDF_COUNT, read_urdf_object
from grasprefine.types import ObjectError


@dataclass(frozen=True)
class ObjectConfig:
    """How objects are loaded.

    Attributes:
        density: kg/m³ for primitives and mesh files (URDF objects carry their own mass).
        limits: sanity limits on size and volume.
        decomposition: CoACD settings for mesh files.
        cache_dir: where decompositions are cached (None: :func:`default_cache_dir`).
    """

    density: float = 500.0
    limits: ObjectLimits = field(default_factory=ObjectLimits)
    decomposition: DecompositionConfig = field(default_factory=DecompositionConfig)
    cache_dir: Path | None = None


PRIMITIVE_RGBA = (0.85, 0.35, 0.15, 1.0)


def _parse_sizes(spec: str, text: str, count: int, usage: str) -> list[float]:
    try:
        sizes = [float(s) for s in text.lower().split("x")]
    except ValueError:
        sizes = []
    if len(sizes) != count or not all(np.isfinite(s) and s > 0 for s in sizes):
        raise ObjectError(spec, f"expected {usage} with positive sizes in metres")
    return sizes


def _load_box(spec: str, args: str, config: ObjectConfig) -> ObjectModel:
    length, width, height = _parse_sizes(spec, args, 3, "box:LxWxH")
    return _primitive(spec, box_vertices(length, width, height), length * width * height, config)


def _load_cylinder(spec: str, args: str, config: ObjectConfig) -> ObjectModel:
    radius, height = _parse_sizes(spec, args, 2, "cylinder:RxH")
    return _primitive(spec, cylinder_vertices(radius, height), np.pi * radius**2 * height, config)


def _primitive(spec: str, vertices: np.ndarray, volume: float, config: ObjectConfig) -> ObjectModel:
    return build_object(spec, [vertices], config.density * volume, config.limits, PRIMITIVE_RGBA)


def _load_urdf(spec: str, args: str, config: ObjectConfig) -> ObjectModel:
    if not args.isdigit() or not 0 <= int(args) < URDF_COUNT:
        raise ObjectError(spec, f"expected urdfs:N with N an integer in 0…{URDF_COUNT - 1}")
    try:
        urdf = read_urdf_object(int(args))
    except (OSError, ValueError, AttributeError) as exc:
        raise ObjectError(spec, f"cannot read its URDF or mesh: {exc}") from exc
    return build_object(spec, urdf.pieces, urdf.mass, config.limits, urdf.rgba)


def _load_mesh_file(spec: str, config: ObjectConfig) -> ObjectModel:
    mesh = load_mesh(Path(spec).expanduser(), spec)
    # Size and degeneracy checks on the whole mesh first: they are cheap, CoACD is not.
    build_object(spec, [mesh.vertices], 1.0, config.limits)
    pieces = decompose_cached(mesh, config.decomposition, config.cache_dir)
    unit = build_object(spec, pieces, 1.0, config.limits)
    volume = sum(hull.volume for hull in unit.hulls)
    return build_object(spec, pieces, config.density * volume, config.limits)


_PREFIXED: dict[str, Callable[[str, str, ObjectConfig], ObjectModel]] = {
    "urdfs": _load_urdf,
    "box": _load_box,
    "cylinder": _load_cylinder,
}
"""Registry of the ``prefix:args`` object sources."""


def load_object(spec: str, config: ObjectConfig | None = None) -> ObjectModel:
    """Load the object named by ``spec`` (see the module docstring).

    Raises:
        ObjectError: unknown prefix, bad arguments, missing or unreadable file, NaN vertices, an object too
            big or degenerate. The message names the object and the problem.
    """
    config = config or ObjectConfig()
    prefix, sep, args = spec.partition(":")
    if sep and prefix in _PREFIXED:
        return _PREFIXED[prefix](spec, args, config)
    if Path(spec).suffix.lower() in (".obj", ".stl", ".ply") or Path(spec).expanduser().exists():
        return _load_mesh_file(spec, config)
    known = ", ".join(f"{p}:…" for p in _PREFIXED)
    raise ObjectError(spec, f"not a mesh path nor a known source ({known})")
