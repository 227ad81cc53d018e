"""Mesh files (``.obj``/``.stl``/``.ply``, metres) decomposed into convex pieces by CoACD, cached on disk."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from grasprefine.types import ObjectError

MESH_SUFFIXES = (".obj", ".stl", ".ply")


@dataclass(frozen=True)
class DecompositionConfig:
    """Settings of CoACD's approximate convex decomposition (they are part of the cache key).

    Attributes:
        threshold: concavity threshold, in CoACD's normalised units (smaller: more, tighter pieces).
        max_convex_hull: cap on the number of pieces (-1: no cap).
        preprocess_resolution: voxel resolution of CoACD's manifold pre-processing.
        resolution: sampling resolution of CoACD's concavity metric.
        mcts_iterations: Monte-Carlo tree search iterations per cut.
        seed: CoACD's random seed (fixed, so a decomposition is reproducible).
    """

    threshold: float = 0.05
    max_convex_hull: int = 16
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_iterations: int = 100
    seed: int = 0


def default_cache_dir() -> Path:
    """``$GRASPREFINE_CACHE_DIR``, else ``$XDG_CACHE_HOME/grasprefine``, else ``~/.cache/grasprefine``."""
    if "GRASPREFINE_CACHE_DIR" in os.environ:
        return Path(os.environ["GRASPREFINE_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "grasprefine"


def load_mesh(path: Path, name: str) -> trimesh.Trimesh:
    """Read a triangle mesh; raises :class:`ObjectError` for missing, empty or non-mesh files."""
    if not path.is_file():
        raise ObjectError(name, f"no such file: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(name, f"unsupported mesh type {path.suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if path.stat().st_size == 0:
        raise ObjectError(name, f"file is empty: {path}")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many unrelated types for unreadable files
        raise ObjectError(name, f"cannot be read as a mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise ObjectError(name, f"holds no triangles: {path}")
    if not np.isfinite(mesh.vertices).all():
        raise ObjectError(name, "has non-finite (NaN or inf) vertices")
    return mesh


def decompose_cached(
    mesh: trimesh.Trimesh, config: DecompositionConfig, cache_dir: Path | None = None, name: str = "mesh"
) -> list[np.ndarray]:
    """Convex pieces (vertex arrays, metres) of ``mesh``, computed once per mesh content and settings.

    A decomposition takes seconds to minutes: while it runs, a line on stderr names the mesh (``name``), says
    where the result will be cached and counts the elapsed time (a ticking bar on a terminal)."""
    key = _cache_key(mesh, config)
    folder = cache_dir if cache_dir is not None else default_cache_dir()
    path = folder / "coacd" / f"{key}.npz"
    if path.is_file():
        with np.load(path) as data:
            return [data[k] for k in sorted(data.files, key=lambda k: int(k.split("_")[1]))]
    with _progress(f"{name}: convex decomposition (CoACD, {len(mesh.faces)} faces; once, cached in {path.parent})"):
        pieces = _decompose(mesh, config)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp.npz")  # threads of one process too
    np.savez_compressed(tmp, **{f"piece_{i}": p for i, p in enumerate(pieces)})
    tmp.replace(path)
    return pieces


@contextlib.contextmanager
def _progress(description: str, tick_s: float = 0.5) -> Iterator[None]:
    """Show ``description`` with the elapsed time on stderr while the body runs (CoACD reports no progress); off a
    terminal (a log file), one line when it starts and one when it ends instead of a ticking line."""
    if not sys.stderr.isatty():
        began = time.perf_counter()
        print(f"{description} …", file=sys.stderr, flush=True)
        yield
        print(f"{description}: done in {time.perf_counter() - began:.1f} s", file=sys.stderr, flush=True)
        return
    from tqdm import tqdm

    bar = tqdm(desc=description, bar_format="{desc}: {elapsed}", file=sys.stderr, mininterval=tick_s)
    done = threading.Event()

    def tick() -> None:
        while not done.wait(tick_s):
            bar.refresh()

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        done.set()
        ticker.join()
        bar.close()


def _cache_key(mesh: trimesh.Trimesh, config: DecompositionConfig) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    digest.update(json.dumps(asdict(config), sort_keys=True).encode())
    return digest.hexdigest()[:32]


def _decompose(mesh: trimesh.Trimesh, config: DecompositionConfig) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int)),
        threshold=config.threshold,
        max_convex_hull=config.max_convex_hull,
        preprocess_resolution=config.preprocess_resolution,
        resolution=config.resolution,
        mcts_iterations=config.mcts_iterations,
        seed=config.seed,
    )
    return [np.asarray(vertices, dtype=float) for vertices, _faces in parts]
