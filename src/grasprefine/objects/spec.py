"""Object specification strings, accepted everywhere (CLI and Python).

* ``urdfs:N``: object N (0–999) of ``pybullet_data/random_urdfs``, read by the URDF loader;
* ``box:LxWxH``: a box with sides L, W, H metres (L along x, W along y, H up);
* ``cylinder:RxH``: an upright cylinder of radius R and height H metres;
* a path to a ``.urdf`` object (collision meshes or primitives, mass, inertia, contact frictions);
* any path to a ``.obj``/``.stl``/``.ply`` mesh in metres, decomposed into convex pieces with CoACD; its
  material may come from a ``materials.csv``/``materials.toml`` beside it (:mod:`grasprefine.objects.sidecar`).

What an object's own description does not give comes from :attr:`ObjectConfig.materials`.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import trimesh

from grasprefine.objects.materials import MaterialDefaults, resolve_material
from grasprefine.objects.meshfile import MESH_SUFFIXES, DecompositionConfig, decompose_cached, load_mesh
from grasprefine.objects.model import ObjectLimits, ObjectModel, build_object, check_pieces, plausible_inertia
from grasprefine.objects.primitives import box_vertices, cylinder_vertices
from grasprefine.objects.sidecar import sidecar_material
from grasprefine.objects.urdf import read_urdf
from grasprefine.objects.urdfs import URDF_COUNT, urdf_path
from grasprefine.types import ObjectError

CONVEX_TOLERANCE = 0.01
"""A single-surface mesh whose volume is within this fraction of its hull's is used as one convex piece."""


@dataclass(frozen=True)
class ObjectConfig:
    """How objects are loaded.

    Attributes:
        materials: mass and friction of objects whose description does not give them (the world's choice:
            :meth:`MaterialDefaults.ideal` keeps the original lenient numbers, :meth:`MaterialDefaults.household`
            the documented realistic ones).
        density: kg/m³, when given, replaces ``materials.density_kg_m3`` (a per-dataset setting).
        limits: sanity limits on size and volume.
        decomposition: CoACD settings for mesh files.
        cache_dir: where decompositions are cached (None: :func:`default_cache_dir`).
    """

    materials: MaterialDefaults = field(default_factory=MaterialDefaults.ideal)
    density: float | None = None
    limits: ObjectLimits = field(default_factory=ObjectLimits)
    decomposition: DecompositionConfig = field(default_factory=DecompositionConfig)
    cache_dir: Path | None = None

    def defaults(self) -> MaterialDefaults:
        """The material defaults with ``density`` applied."""
        if self.density is None:
            return self.materials
        return replace(self.materials, density_kg_m3=self.density, density_source="ObjectConfig.density")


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
    material = resolve_material(spec, volume, None, config.defaults())
    return build_object(spec, [vertices], material, config.limits, PRIMITIVE_RGBA)


def _load_random_urdf(spec: str, args: str, config: ObjectConfig) -> ObjectModel:
    if not args.isdigit() or not 0 <= int(args) < URDF_COUNT:
        raise ObjectError(spec, f"expected urdfs:N with N an integer in 0…{URDF_COUNT - 1}")
    try:
        path = urdf_path(int(args))
    except FileNotFoundError as exc:
        raise ObjectError(spec, str(exc)) from exc
    return _load_urdf_file(spec, path, config, pieces_are_groups=True)


def _load_urdf_file(spec: str, path: Path, config: ObjectConfig, pieces_are_groups: bool = False) -> ObjectModel:
    urdf = read_urdf(path, spec, pieces_are_groups)
    pieces = list(urdf.geometry.pieces)
    for surface in urdf.geometry.surfaces:
        pieces += _convex_pieces(spec, surface, config)
    _, hulls = check_pieces(spec, pieces, config.limits)
    volume = sum(h.volume for h in hulls)
    material = resolve_material(spec, volume, urdf.material, config.defaults())
    obj = build_object(spec, pieces, material, config.limits, urdf.rgba)
    if urdf.inertia is not None and plausible_inertia(urdf.inertia, obj.mass_properties().inertia):
        obj = replace(obj, inertia=urdf.inertia, inertia_source=f"urdf: {path}")
    return obj


def _convex_pieces(spec: str, mesh: trimesh.Trimesh, config: ObjectConfig) -> list[np.ndarray]:
    """One piece for a convex surface, else CoACD's pieces (cached)."""
    hull = mesh.convex_hull
    if mesh.is_volume and abs(mesh.volume - hull.volume) <= CONVEX_TOLERANCE * hull.volume:
        return [np.asarray(mesh.vertices, dtype=float)]
    return decompose_cached(mesh, config.decomposition, config.cache_dir, name=spec)


def _load_mesh_file(spec: str, config: ObjectConfig) -> ObjectModel:
    path = Path(spec).expanduser()
    mesh = load_mesh(path, spec)
    # Size and degeneracy checks on the whole mesh first: they are cheap, CoACD is not.
    check_pieces(spec, [mesh.vertices], config.limits)
    override = sidecar_material(path)
    pieces = decompose_cached(mesh, config.decomposition, config.cache_dir, name=spec)
    _, hulls = check_pieces(spec, pieces, config.limits)
    material = resolve_material(spec, sum(h.volume for h in hulls), override, config.defaults())
    return build_object(spec, pieces, material, config.limits)


_PREFIXED: dict[str, Callable[[str, str, ObjectConfig], ObjectModel]] = {
    "urdfs": _load_random_urdf,
    "box": _load_box,
    "cylinder": _load_cylinder,
}
"""Registry of the ``prefix:args`` object sources."""


def load_object(spec: str, config: ObjectConfig | None = None) -> ObjectModel:
    """Load the object named by ``spec`` (see the module docstring).

    Raises:
        ObjectError: unknown prefix, bad arguments, missing or unreadable file, malformed URDF, a mesh it
            names that is missing, NaN vertices, a non-positive mass, a bad material table, an object too big or
            degenerate. The message names the object (and the file) and the problem.
    """
    config = config or ObjectConfig()
    prefix, sep, args = spec.partition(":")
    if sep and prefix in _PREFIXED:
        return _PREFIXED[prefix](spec, args, config)
    path = Path(spec).expanduser()
    if path.suffix.lower() == ".urdf":
        return _load_urdf_file(spec, path, config)
    if path.suffix.lower() in MESH_SUFFIXES or path.exists():
        return _load_mesh_file(spec, config)
    known = ", ".join(f"{p}:…" for p in _PREFIXED)
    raise ObjectError(spec, f"not a URDF or mesh path nor a known source ({known})")


def seed_key(spec: str) -> str:
    """The part of an object's specification that seeds its random draws (sensor noise, per-object seeds): a
    URDF's or mesh's file name, so that one file draws the same numbers whichever folder or spelling names it
    (``../kit/mug.obj``, ``/home/me/kit/mug.obj``) and on every machine; a prefixed source (``urdfs:N``,
    ``box:…``) in full."""
    prefix, sep, _ = spec.partition(":")
    if sep and prefix in _PREFIXED:
        return spec
    return Path(spec).name


def object_seed(spec: str) -> int:
    """The integer an object contributes to the seeds of its random draws: CRC-32 of its :func:`seed_key`."""
    return zlib.crc32(seed_key(spec).encode())


def dataset_objects(path: str | Path) -> list[str]:
    """Specification strings of a dataset folder's objects, sorted by path.

    A folder of URDF objects (``*/model.urdf``, any ``*/*.urdf``, or ``*.urdf`` directly inside) lists its
    URDF files; otherwise the folder lists its ``.obj``/``.stl``/``.ply`` meshes.

    Raises:
        ObjectError: the path is not a folder, or holds neither URDF objects nor meshes.
    """
    folder = Path(path).expanduser()
    if not folder.is_dir():
        raise ObjectError(str(path), "dataset is not a folder")
    urdfs = sorted({*folder.glob("*.urdf"), *folder.glob("*/*.urdf")})
    if urdfs:
        return [str(p) for p in urdfs]
    meshes = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not meshes:
        raise ObjectError(str(path), f"dataset folder holds no URDF objects nor {'/'.join(MESH_SUFFIXES)} meshes")
    return [str(p) for p in meshes]
