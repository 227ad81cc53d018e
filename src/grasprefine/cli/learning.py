"""Commands that build what the learned refiner learns from: ``dataset fetch`` (object meshes), ``dataset
grasps`` (a grasp dataset) and ``train`` (the grasp-quality network)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from grasprefine.cli.common import (
    DEFAULTS,
    GripperOpt,
    JsonOpt,
    TrialsOpt,
    WorldOpt,
    command,
    emit,
    fail,
    names_of,
    sim_config,
    world_objective,
)
from grasprefine.datasets import DATASETS
from grasprefine.learning.config import TrainConfig
from grasprefine.learning.dataset import DatasetConfig
from grasprefine.objects.urdfs import urdfs_range
from grasprefine.sim.worlds import COMMAND_WORLD

GRASP_DATASET = DatasetConfig()
"""The grasp dataset's defaults, quoted in the help texts."""


@command
def dataset_fetch(
    name: Annotated[str, typer.Argument(metavar="NAME", help=f"Dataset: {names_of(DATASETS)}.")],
    out: Annotated[Path | None, typer.Option(help="Folder to fill (default data/NAME).")] = None,
    source: Annotated[
        Path | None, typer.Option("--from", help="Copy from this folder (an offline copy) instead of downloading.")
    ] = None,
    url: Annotated[str | None, typer.Option(help="Download from this base URL instead of the pinned source.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Download (or copy with --from) a dataset's pinned files and check each one's SHA-256."""
    from grasprefine.datasets import fetch

    result = fetch(name, out or Path("data") / name, source=source, base_url=url)
    emit(
        as_json,
        result.to_dict(),
        lambda: [
            f"{name}: {result.fetched} files fetched from {result.source}, {result.present} already present, "
            f"all checksums match; use --dataset {result.folder}"
        ],
    )


@command
def dataset_grasps(
    out: Annotated[Path, typer.Option(help="Dataset folder: manifest.json and shards/ (resumed when it exists).")],
    urdfs: Annotated[
        str, typer.Option(help="urdfs objects FIRST:STOP (0:800: the training and validation objects; '': none).")
    ] = "0:800",
    objects: Annotated[
        list[str] | None,
        typer.Option("--object", help="Also this object (repeatable); any but urdfs 0–799 is a test object."),
    ] = None,
    candidates: Annotated[
        int, typer.Option(min=1, help="Labeller candidates drawn per object.")
    ] = GRASP_DATASET.candidates_per_object,
    grasps: Annotated[
        int, typer.Option(min=1, help="Grasps per candidate: the candidate and perturbations of it.")
    ] = GRASP_DATASET.grasps_per_candidate,
    trials: TrialsOpt = GRASP_DATASET.trials,
    seed: Annotated[
        int, typer.Option(min=0, help="Seed of the grasp draws (trials use the refinement sessions' seed 0).")
    ] = 0,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    cache: Annotated[
        Path | None, typer.Option(help="SQLite trial cache shared with refinement: read, and extended.")
    ] = None,
    robust: Annotated[
        bool | None,
        typer.Option(
            "--robust/--no-robust",
            help="Also label robust success (10–50 uncertainty samples per grasp; default: where the world's "
            "objective is robust).",
        ),
    ] = None,
    world: WorldOpt = COMMAND_WORLD,
    gripper: GripperOpt = DEFAULTS.sim.gripper.model,
    as_json: JsonOpt = False,
) -> None:
    """Build (or resume) a grasp dataset: grasps around labeller candidates, aligned depth crops, trial labels;
    the grasps, trials and the crop's extent follow ``--gripper``."""
    import time

    from grasprefine.learning.crop import CropConfig
    from grasprefine.learning.dataset import build_dataset
    from grasprefine.objectives.robust import RobustConfig

    try:
        specs = urdfs_range(urdfs) + list(objects or ())
    except ValueError as error:
        fail(f"--urdfs {error}")
    if not specs:
        fail("no objects: give --urdfs FIRST:STOP or --object")
    simulation = sim_config(DEFAULTS.sim.camera.backend, world, gripper=gripper)
    if robust is None:
        robust = world_objective(None, world) == "robust"
    config = dataclasses.replace(
        GRASP_DATASET,
        candidates_per_object=candidates,
        grasps_per_candidate=grasps,
        trials=trials,
        robust=RobustConfig() if robust else None,
        crop=CropConfig.for_opening(simulation.gripper.max_opening),
    )
    started = time.perf_counter()
    manifest = build_dataset(out, specs, config, simulation, seed=seed, workers=workers, cache_path=cache)
    entries = {spec: manifest["objects"][spec] for spec in dict.fromkeys(specs)}
    payload = {
        "folder": str(out),
        "objects": len(entries),
        "splits": {split: sum(e["split"] == split for e in entries.values()) for split in ("train", "val", "test")},
        "grasps": sum(e["grasps"] for e in entries.values()),
        "successes": sum(e["successes"] for e in entries.values()),
        "without_grasps": {spec: e["reason"] for spec, e in entries.items() if e["reason"]},
        "settings_digest": manifest["settings_digest"],
        "seconds": time.perf_counter() - started,
    }
    splits = ", ".join(f"{count} {split}" for split, count in payload["splits"].items())
    emit(
        as_json,
        payload,
        lambda: [
            f"{out}: {payload['objects']} objects ({splits}), {payload['grasps']} grasps, {payload['successes']} "
            f"succeeded in all {trials} trials, {len(payload['without_grasps'])} objects without grasps; "
            f"settings digest {payload['settings_digest']}; {payload['seconds']:.0f} s"
        ],
    )


@command
def train(
    data: Annotated[Path, typer.Option(help="Grasp dataset folder (of `dataset grasps`).")],
    out: Annotated[
        Path, typer.Option(help="Folder to write model.pt, curves.png, calibration.png and training.json into.")
    ],
    seed: Annotated[int, typer.Option(min=0, help="Seed of the initial weights, the batch order and the flips.")] = 0,
    epochs: Annotated[int, typer.Option(min=1, help="Passes over the training grasps.")] = TrainConfig().epochs,
    objective: Annotated[
        str | None,
        typer.Option(
            help="What the network learns: paper (success in all N trials) or robust (the robust success rate; "
            "a dataset built with --robust). Default: robust where the dataset has robust labels, else paper."
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Train the grasp-quality network on a dataset's train objects, validated on its val objects."""
    from grasprefine.learning.dataset import read_manifest
    from grasprefine.learning.training import train as train_model
    from grasprefine.learning.training import write_training

    try:
        if objective is None:
            objective = "paper" if read_manifest(data)["dataset_config"].get("robust") is None else "robust"
        config = TrainConfig(epochs=epochs, objective=objective)
        result = train_model(data, config, seed=seed)
    except ValueError as error:
        fail(str(error))
    paths = write_training(result, out)
    payload = {name: str(path) for name, path in paths.items()} | result.to_dict()
    grasps, objects = payload["grasps"], payload["objects"]
    emit(
        as_json,
        payload,
        lambda: [
            f"{paths['model']}: trained on {grasps['train']} grasps of {objects['train']} objects in "
            f"{result.seconds:.0f} s; best epoch {payload['best_epoch']} of {len(result.history['train_loss'])} on "
            f"{grasps['val']} grasps of {objects['val']} unseen objects: loss {payload['val_loss']:.3f}, accuracy "
            f"{payload['val_accuracy']:.3f}, ROC AUC {payload['val_auc']:.3f}, expected calibration error "
            f"{'–' if payload['val_ece'] is None else format(payload['val_ece'], '.3f')} ({payload['objective']} "
            f"objective); settings digest "
            f"{payload['settings_digest']}; curves {paths['curves']}, reliability diagram {paths['calibration']}"
        ],
    )
