"""Grasp datasets from simulation: labelled grasps around geometric candidates, with grasp-aligned depth crops.

Layout of a dataset folder (format ``grasprefine-grasps/1``)::

    manifest.json          format, simulator-settings digest and settings, dataset config, seed, objects and
                           their splits; written first, so a resumed build checks it before adding a shard
    shards/<object>.npz    one NumPy ``.npz`` (compressed) per object, written atomically when it is complete

Each shard holds, for its K grasps (K = 0 for an object without candidates; ``reason`` says why):

=================  ===================  =====================================================================
array              shape, dtype         meaning
=================  ===================  =====================================================================
``crops``          (K, S, S) float16    heights above the table in metres, aligned to the grasp (:mod:`.crop`)
``rects``          (K, 4) float64       the grasp (x px, y px, θ deg, w px) on the object's overhead image
``opening_m``      (K,) float32         the opening on the table plane, metres (the model's scalar input)
``candidate``      (K,) int16           index of the labeller candidate it was drawn around
``perturbed``      (K,) bool            False for the candidate itself, True for a perturbation of it
``success``        (K,) bool            all N trials succeeded
``success_rate``   (K,) float32         fraction of the N trials that succeeded
``score``          (K,) float32         mean score over the trials (paper eq. 1)
``outcomes``       (K, N) int8          each trial's outcome, as an index into :data:`OUTCOMES`
``object``         () str               the object specification; ``split`` () str its split; ``reason``
``robust_p``       (K,) float32         robust success rate over the uncertainty samples (only with ``robust``)
``robust_samples`` (K,) int16           samples it took (sequential estimate; only with ``robust``)
``robust_success`` (K,) bool            robust success: ``robust_p`` ≥ the target (only with ``robust``)
=================  ===================  =====================================================================

Grasps are drawn, per candidate, on the refinement lattice around it (:class:`~grasprefine.refinement.GraspLattice`),
half of them close to the candidate and half uniformly over the refinement neighbourhood, so that near-misses
and failures are both well represented. Draws are seeded by (seed, object), so a shard is the same whichever
objects are built with it, in any order. Trials use the refinement sessions' seeds and cache keys, so a shared
:class:`~grasprefine.objectives.ResultCache` file answers any grasp simulated before.
"""

from __future__ import annotations

import dataclasses
import json
import re
import sys
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grasprefine.differences import differing_settings
from grasprefine.lattice import STEP, GraspLattice, lattice_around
from grasprefine.learning.crop import CropConfig, grasp_crops, opening_m
from grasprefine.logs import above_bars, spawn_pool
from grasprefine.objectives.paper import TRIALS, ResultCache, cached_results
from grasprefine.objectives.robust import RobustConfig, estimate_robust
from grasprefine.objects import object_seed
from grasprefine.objects.urdfs import URDF_COUNT
from grasprefine.sim import Engine, SimConfig
from grasprefine.types import GraspRefineError, GraspResult, Outcome

FORMAT = "grasprefine-grasps/1"
"""Format tag of the manifest."""
OUTCOMES = tuple(Outcome)
"""Outcome codes of the ``outcomes`` array, by index."""
SPLITS = {"train": range(0, 700), "val": range(700, 800), "test": range(800, URDF_COUNT)}
"""``urdfs`` object indices of each split; every other object (meshes, primitives) is ``test``."""


class DatasetError(GraspRefineError):
    """A dataset folder cannot be built on or read (other settings, other format, missing files)."""


@dataclass(frozen=True)
class DatasetConfig:
    """How grasps are drawn and labelled.

    Attributes:
        candidates_per_object: labeller candidates drawn (seeded, without replacement) per object.
        grasps_per_candidate: grasps per drawn candidate: the candidate itself and perturbations of it.
        near_fraction: fraction of the perturbations drawn close to the candidate (Gaussian, ``near_std``);
            the others uniformly within ± ``offset``.
        near_std: standard deviations of close perturbations (x px, y px, θ deg, w px).
        offset: half-widths of the refinement neighbourhood (x px, y px, θ deg, w px).
        trials: trials per grasp (N).
        trial_seed: seed of the trial perturbations and of the modelled depth sensor's noise (0: the refinement
            sessions' default); labeller and crops see the depth as that sensor reports it.
        crop: the crop geometry.
        robust: also label each grasp with its robust success under these settings
            (:mod:`grasprefine.objectives.robust`, seeded by ``trial_seed``; 10–50 trials per grasp); None: no
            robust labels.
    """

    candidates_per_object: int = 4
    grasps_per_candidate: int = 6
    near_fraction: float = 0.5
    near_std: tuple[float, float, float, float] = (3.0, 3.0, 8.0, 4.0)
    offset: tuple[float, float, float, float] = (20.0, 20.0, 45.0, 20.0)
    trials: int = TRIALS
    trial_seed: int = 0
    crop: CropConfig = field(default_factory=CropConfig)
    robust: RobustConfig | None = None

    def __post_init__(self) -> None:
        if self.candidates_per_object < 1 or self.grasps_per_candidate < 1 or self.trials < 1:
            raise ValueError(f"candidates, grasps per candidate and trials must be at least 1, got {self}")
        if not 0.0 <= self.near_fraction <= 1.0:
            raise ValueError(f"near_fraction must be in [0, 1], got {self.near_fraction}")


def split_of(spec: str) -> str:
    """The split of an object: ``urdfs:N`` by :data:`SPLITS`; anything else is ``test`` (never trained on)."""
    match = re.fullmatch(r"urdfs:(\d+)", spec)
    if match is None:
        return "test"
    index = int(match.group(1))
    return next(name for name, indices in SPLITS.items() if index in indices)


def shard_name(spec: str) -> str:
    """The shard file name of an object (its specification with unsafe characters replaced, plus a hash)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(spec).name if "/" in spec else spec)
    return f"{safe}-{zlib.crc32(spec.encode()):08x}.npz"


def object_rng(seed: int, spec: str) -> np.random.Generator:
    """The generator of one object's grasp draws, from (seed, :func:`~grasprefine.objects.object_seed`)."""
    return np.random.default_rng([seed, object_seed(spec)])


def manifest_header(config: DatasetConfig, sim_config: SimConfig, seed: int) -> dict[str, Any]:
    """What must match for shards to belong to the same dataset (JSON-ready: tuples as lists)."""
    header = {
        "format": FORMAT,
        "settings_digest": sim_config.digest,
        "sim_config": sim_config.to_dict(),
        "dataset_config": dataclasses.asdict(config),
        "seed": seed,
    }
    return json.loads(json.dumps(header))


def build_dataset(
    folder: Path,
    objects: Sequence[str],
    config: DatasetConfig | None = None,
    sim_config: SimConfig | None = None,
    seed: int = 0,
    workers: int = 1,
    cache_path: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Build (or resume) a dataset of ``objects`` in ``folder``; returns the manifest.

    Objects whose shard exists are skipped; a folder built under other simulator settings, dataset settings or
    seed is refused. ``workers`` processes build shards in parallel (one simulator thread each).

    Raises:
        DatasetError: ``folder`` holds a dataset with another header.
    """
    from tqdm import tqdm

    config = config or DatasetConfig()
    sim_config = sim_config or SimConfig()
    header = manifest_header(config, sim_config, seed)
    manifest = _open_manifest(folder, header)
    (folder / "shards").mkdir(parents=True, exist_ok=True)
    todo = [spec for spec in dict.fromkeys(objects) if not (folder / "shards" / shard_name(spec)).exists()]
    jobs = [(folder, spec, config, sim_config, seed, cache_path) for spec in todo]
    bar = tqdm(total=len(jobs), desc="dataset", unit="obj", disable=not progress, file=sys.stderr)
    with bar, above_bars():
        for spec, count, reason in _map(_build_shard, jobs, workers):
            bar.update()
            bar.set_postfix_str(f"{spec}: {count} grasps" if not reason else f"{spec}: {reason[:40]}")
    for spec in dict.fromkeys(objects):
        with np.load(folder / "shards" / shard_name(spec)) as shard:
            manifest["objects"][spec] = {
                "split": str(shard["split"]),
                "shard": shard_name(spec),
                "grasps": len(shard["success"]),
                "successes": int(shard["success"].sum()),
                "reason": str(shard["reason"]),
            }
    _write_json(folder / "manifest.json", manifest)
    return manifest


def _map(function: Callable, jobs: list, workers: int) -> Iterator:
    """``function`` over ``jobs`` in this process, or in ``workers`` spawned processes (results as they end)."""
    if workers <= 1:
        yield from map(function, jobs)
        return
    with spawn_pool(workers) as pool:
        yield from pool.map(function, jobs)


def _open_manifest(folder: Path, header: dict[str, Any]) -> dict[str, Any]:
    path = folder / "manifest.json"
    if path.exists():
        manifest = json.loads(path.read_text())
        wanted, found = _identity(header, header), _identity(manifest, header)
        for key, value in wanted.items():
            if value != found[key]:
                detail = (
                    f"digest {found[key]} ≠ {value}"
                    if key == "settings_digest"
                    else differing_settings({key: found[key]}, {key: value}, "in the folder")
                )
                raise DatasetError(f"{folder} holds a dataset built under other settings ({detail}); use a new folder")
        return manifest
    folder.mkdir(parents=True, exist_ok=True)
    manifest = {**header, "splits": {k: [v.start, v.stop] for k, v in SPLITS.items()}, "objects": {}}
    _write_json(path, manifest)
    return manifest


def _identity(record: dict[str, Any], header: dict[str, Any]) -> dict[str, Any]:
    """What of ``record`` (a header or a manifest) must match for a folder to be extended: every key of
    ``header`` but ``sim_config``, and the camera backend. The settings digest is the identity of the simulator's
    settings; ``sim_config`` only records them, and a setting added since (at the value that keeps digests) must
    not refuse a folder built before it. The camera backend, which the digest leaves out, renders the depth the
    labels come from."""
    identity = {key: record.get(key) for key in header if key != "sim_config"}
    identity["camera backend"] = record.get("sim_config", {}).get("camera", {}).get("backend")
    return identity


def _write_json(path: Path, data: dict[str, Any]) -> None:
    partial = path.with_suffix(".partial")
    partial.write_text(json.dumps(data, indent=1))
    partial.replace(path)


def _build_shard(job: tuple[Path, str, DatasetConfig, SimConfig, int, Path | None]) -> tuple[str, int, str]:
    """Label one object's grasps and write its shard; returns (object, grasps, reason for none)."""
    folder, spec, config, sim_config, seed, cache_path = job
    arrays, reason = object_grasps(spec, config, sim_config, seed, cache_path)
    path = folder / "shards" / shard_name(spec)
    partial = path.with_suffix(".partial.npz")
    np.savez_compressed(partial, **arrays, object=spec, split=split_of(spec), reason=reason)
    partial.replace(path)
    return spec, len(arrays["success"]), reason


def object_grasps(
    spec: str, config: DatasetConfig, sim_config: SimConfig, seed: int, cache_path: Path | None = None
) -> tuple[dict[str, np.ndarray], str]:
    """One object's drawn grasps, crops and labels (see the module docstring), and why there are none."""
    from grasprefine.evaluation import label_simulator_image
    from grasprefine.sim import make_engine

    try:
        sim = make_engine(spec, sim_config)
    except GraspRefineError as error:
        return _empty(config), f"error: {error}"
    try:
        if sim.exceeds_gripper:
            return _empty(config), "excluded: wider than the gripper's opening"
        candidates = label_simulator_image(sim, seed=config.trial_seed).candidates
        if not candidates:
            return _empty(config), "no candidates"
        rng = object_rng(seed, spec)
        chosen = rng.choice(len(candidates), size=min(config.candidates_per_object, len(candidates)), replace=False)
        rects, origin, perturbed = [], [], []
        for index in sorted(chosen.tolist()):
            drawn = _draw_around(lattice_around(sim, candidates[index].rect), config, rng)
            rects += drawn
            origin += [index] * len(drawn)
            perturbed += [False] + [True] * (len(drawn) - 1)
        results = _evaluate(sim, rects, config, cache_path)
        crops = grasp_crops(sim.sensed_depth(config.trial_seed), rects, sim.camera, config.crop)
        robust = (
            []
            if config.robust is None
            else [estimate_robust(sim, r, config.robust, config.trial_seed, workers=1) for r in rects]
        )
    finally:
        sim.close()
    return {
        **_robust_arrays(config, robust),
        "crops": crops.astype(np.float16),
        "rects": np.array([r.as_tuple() for r in rects], dtype=np.float64),
        "opening_m": np.array([opening_m(r, sim.camera) for r in rects], dtype=np.float32),
        "candidate": np.array(origin, dtype=np.int16),
        "perturbed": np.array(perturbed, dtype=bool),
        "success": np.array([r.success for r in results], dtype=bool),
        "success_rate": np.array([np.mean([t.success for t in r.trials]) for r in results], dtype=np.float32),
        "score": np.array([r.score for r in results], dtype=np.float32),
        "outcomes": np.array([[OUTCOMES.index(t.outcome) for t in r.trials] for r in results], dtype=np.int8),
    }, ""


def _draw_around(lattice: GraspLattice, config: DatasetConfig, rng: np.random.Generator) -> list:
    """The candidate (``lattice.start``) and ``grasps_per_candidate - 1`` perturbations of it, on its
    refinement lattice."""
    count = config.grasps_per_candidate - 1
    near = rng.random(count) < config.near_fraction
    offsets = np.where(
        near[:, None],
        rng.standard_normal((count, 4)) * np.asarray(config.near_std),
        rng.uniform(-1.0, 1.0, (count, 4)) * np.asarray(config.offset),
    )
    states = [np.zeros(4, dtype=np.int64)] + [lattice.clip(np.round(o / STEP)) for o in offsets]
    return [lattice.rect(state) for state in states]


def _evaluate(sim: Engine, rects: list, config: DatasetConfig, cache_path: Path | None) -> list[GraspResult]:
    """The grasps' N-trial results, from the cache file where it has them (new results are added to it)."""
    cache = ResultCache(cache_path) if cache_path is not None else None
    try:
        answers = cached_results(sim, rects, config.trials, config.trial_seed, cache, workers=1)
    finally:
        if cache is not None:
            cache.close()
    return [result for result, _ in answers]


def _robust_arrays(config: DatasetConfig, estimates: list) -> dict[str, np.ndarray]:
    """The robust labels of the grasps (none without ``config.robust``)."""
    if config.robust is None:
        return {}
    return {
        "robust_p": np.array([e.p for e in estimates], dtype=np.float32),
        "robust_samples": np.array([e.samples for e in estimates], dtype=np.int16),
        "robust_success": np.array([e.success for e in estimates], dtype=bool),
    }


def _empty(config: DatasetConfig) -> dict[str, np.ndarray]:
    size = config.crop.size
    return {
        **_robust_arrays(config, []),
        "crops": np.zeros((0, size, size), dtype=np.float16),
        "rects": np.zeros((0, 4), dtype=np.float64),
        "opening_m": np.zeros(0, dtype=np.float32),
        "candidate": np.zeros(0, dtype=np.int16),
        "perturbed": np.zeros(0, dtype=bool),
        "success": np.zeros(0, dtype=bool),
        "success_rate": np.zeros(0, dtype=np.float32),
        "score": np.zeros(0, dtype=np.float32),
        "outcomes": np.zeros((0, config.trials), dtype=np.int8),
    }


@dataclass(frozen=True)
class GraspArrays:
    """Shards of one or more splits concatenated, for training.

    Attributes:
        crops: (K, S, S) float32 heights above the table, metres.
        opening_m: (K,) float32 openings, metres.
        success: (K,) float32, 1 where all trials succeeded.
        score: (K,) float32 mean scores.
        object_index: (K,) int, index into ``objects`` of each grasp's object.
        objects: the objects, in shard order.
        robust_p: (K,) float32 robust success rates over the uncertainty samples (None: the dataset was built
            without robust labels, or has no grasps).
    """

    crops: np.ndarray
    opening_m: np.ndarray
    success: np.ndarray
    score: np.ndarray
    object_index: np.ndarray
    objects: tuple[str, ...]
    robust_p: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.success)


def read_manifest(folder: Path) -> dict[str, Any]:
    """The manifest of a dataset folder.

    Raises:
        DatasetError: no manifest, or another format.
    """
    path = folder / "manifest.json"
    if not path.is_file():
        raise DatasetError(f"{folder} is not a grasp dataset (no manifest.json)")
    manifest = json.loads(path.read_text())
    if manifest.get("format") != FORMAT:
        raise DatasetError(f"{folder}: format {manifest.get('format')!r} is not {FORMAT!r}")
    return manifest


def load_split(folder: Path, split: str) -> GraspArrays:
    """Every grasp of the objects of ``split`` in the dataset at ``folder``."""
    manifest = read_manifest(folder)
    objects = tuple(spec for spec, entry in manifest["objects"].items() if entry["split"] == split)
    robust = manifest["dataset_config"].get("robust") is not None
    parts: dict[str, list[np.ndarray]] = {"crops": [], "opening_m": [], "success": [], "score": [], "object": []}
    parts |= {"robust_p": []} if robust else {}
    for index, spec in enumerate(objects):
        with np.load(folder / "shards" / manifest["objects"][spec]["shard"]) as shard:
            parts["crops"].append(shard["crops"].astype(np.float32))
            parts["opening_m"].append(shard["opening_m"])
            parts["success"].append(shard["success"].astype(np.float32))
            parts["score"].append(shard["score"])
            parts["object"].append(np.full(len(shard["success"]), index))
            if robust:
                parts["robust_p"].append(shard["robust_p"])
    size = manifest["dataset_config"]["crop"]["size"]
    if not objects:
        return GraspArrays(np.zeros((0, size, size), np.float32), *(np.zeros(0, np.float32),) * 3, np.zeros(0, int), ())
    return GraspArrays(
        *(np.concatenate(parts[k]) for k in ("crops", "opening_m", "success", "score", "object")),
        objects,
        np.concatenate(parts["robust_p"]) if robust else None,
    )
