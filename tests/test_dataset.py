"""Grasp datasets: seeded and reproducible records, crops aligned to their grasps, resume, no mixed physics."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from grasprefine.grippers import GRIPPERS
from grasprefine.lattice import STEP, lattice_around
from grasprefine.learning.crop import grasp_crops
from grasprefine.learning.dataset import (
    OUTCOMES,
    SPLITS,
    DatasetConfig,
    DatasetError,
    build_dataset,
    load_split,
    read_manifest,
    shard_name,
    split_of,
)
from grasprefine.objectives.paper import ResultCache, cache_key
from grasprefine.sim import GraspSimulator, SimConfig
from grasprefine.types import GraspRect, Outcome

TINY = DatasetConfig(candidates_per_object=2, grasps_per_candidate=3)
OBJECTS = ["urdfs:0", "urdfs:700"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A dataset of one training and one validation object, 2 candidates × 3 grasps each."""
    folder = tmp_path_factory.mktemp("tiny") / "data"
    cache = folder.parent / "trials.sqlite"
    return folder, build_dataset(folder, OBJECTS, TINY, seed=5, cache_path=cache, progress=False), cache


def _shard(folder, spec):
    with np.load(folder / "shards" / shard_name(spec)) as shard:
        return {key: shard[key] for key in shard.files}


def test_manifest_records_settings_splits_and_counts(tiny):
    folder, manifest, _ = tiny
    assert read_manifest(folder) == manifest
    assert manifest["settings_digest"] == SimConfig().digest
    assert manifest["seed"] == 5 and manifest["dataset_config"]["grasps_per_candidate"] == 3
    assert {spec: entry["split"] for spec, entry in manifest["objects"].items()} == {
        "urdfs:0": "train",
        "urdfs:700": "val",
    }
    for spec, entry in manifest["objects"].items():
        shard = _shard(folder, spec)
        assert entry["grasps"] == len(shard["success"]) == 6
        assert entry["successes"] == int(shard["success"].sum())


def test_records_are_labelled_consistently_and_crops_are_aligned(tiny):
    folder, _, cache_path = tiny
    shard = _shard(folder, "urdfs:0")
    successes = shard["outcomes"] >= OUTCOMES.index(Outcome.LIFTED_ROTATED)
    np.testing.assert_array_equal(shard["success"], successes.all(axis=1))
    np.testing.assert_allclose(shard["success_rate"], successes.mean(axis=1))
    assert (shard["perturbed"] == [False, True, True, False, True, True]).all()
    sim = GraspSimulator("urdfs:0")
    rects = [GraspRect(*r) for r in shard["rects"].tolist()]
    expected = grasp_crops(sim.image.depth, rects, sim.camera, TINY.crop).astype(np.float16)
    np.testing.assert_array_equal(shard["crops"], expected)
    # Grasps lie on the refinement lattice of their candidate, within the refinement neighbourhood.
    for rect, candidate in zip(rects, shard["candidate"], strict=True):
        start = rects[3 * (candidate != shard["candidate"][0])]
        lattice = lattice_around(sim, start)
        offsets = np.array(rect.as_tuple()) - np.array(start.as_tuple())
        offsets[2] = (offsets[2] + 90) % 180 - 90
        assert np.allclose(offsets / [1, 1, 2, 2], np.round(offsets / [1, 1, 2, 2]), atol=1e-3)
        assert (np.abs(offsets) <= np.add(TINY.offset, STEP)).all()
        assert lattice.min_width_px <= rect.w <= lattice.max_width_px + 1e-9
    # The trial cache holds every record's result under the refinement sessions' key.
    cache = ResultCache(cache_path)
    result = cache.get(cache_key("urdfs:0", rects[1], 3, 0, 0, sim.config.digest))
    cache.close()
    assert result is not None and result.score == pytest.approx(float(shard["score"][1]), abs=1e-6)


def test_records_are_reproducible_by_seed_and_resume_skips_finished_shards(tiny, tmp_path):
    folder, _, _ = tiny
    again = build_dataset(tmp_path / "again", OBJECTS[:1], TINY, seed=5, progress=False)
    first, second = _shard(folder, "urdfs:0"), _shard(tmp_path / "again", "urdfs:0")
    for key in first:
        np.testing.assert_array_equal(first[key], second[key])
    other = build_dataset(tmp_path / "other", OBJECTS[:1], TINY, seed=6, progress=False)
    assert not np.array_equal(_shard(tmp_path / "other", "urdfs:0")["rects"], first["rects"])
    shard = tmp_path / "again" / "shards" / shard_name("urdfs:0")
    written = shard.stat().st_mtime_ns
    resumed = build_dataset(tmp_path / "again", OBJECTS[:1], TINY, seed=5, progress=False)
    assert shard.stat().st_mtime_ns == written and resumed["objects"] == again["objects"]
    assert other["objects"]["urdfs:0"]["grasps"] == 6


def test_a_dataset_is_never_extended_under_other_physics_or_settings(tiny):
    folder, _, _ = tiny
    before = json.loads((folder / "manifest.json").read_text())
    physics = SimConfig(physics=dataclasses.replace(SimConfig().physics, timestep=0.001))
    with pytest.raises(DatasetError, match="digest"):
        build_dataset(folder, ["urdfs:1"], TINY, sim_config=physics, seed=5, progress=False)
    with pytest.raises(DatasetError, match="seed: 5 in the folder, 6 asked"):
        build_dataset(folder, ["urdfs:1"], TINY, seed=6, progress=False)
    from grasprefine.objectives.robust import RobustConfig

    robust = dataclasses.replace(TINY, robust=RobustConfig())  # e.g. the realistic world's robust labels
    with pytest.raises(DatasetError, match=r'dataset_config\.robust: null in the folder, \{"target_p": 0\.9'):
        build_dataset(folder, ["urdfs:1"], robust, seed=5, progress=False)
    raycast = SimConfig(camera=dataclasses.replace(SimConfig().camera, backend="raycast"))  # not in the digest
    with pytest.raises(DatasetError, match="camera backend"):
        build_dataset(folder, ["urdfs:1"], TINY, sim_config=raycast, seed=5, progress=False)
    assert json.loads((folder / "manifest.json").read_text()) == before
    assert not (folder / "shards" / shard_name("urdfs:1")).exists()


def test_a_dataset_recorded_before_a_digest_keeping_setting_resumes(tiny):
    folder, _, _ = tiny
    manifest_path = folder / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    del manifest["sim_config"]["scene"]["drop_pose"]  # as written before the setting existed
    manifest_path.write_text(json.dumps(manifest))
    resumed = build_dataset(folder, OBJECTS, TINY, seed=5, progress=False)
    assert resumed["objects"] == manifest["objects"] and "drop_pose" not in resumed["sim_config"]["scene"]


def test_splits_share_no_object(tiny):
    folder, _, _ = tiny
    train, val = load_split(folder, "train"), load_split(folder, "val")
    assert train.objects == ("urdfs:0",) and val.objects == ("urdfs:700",)
    assert len(train) == len(val) == 6 and train.crops.shape == (6, 64, 64)
    assert len(load_split(folder, "test")) == 0
    indices = [set(r) for r in SPLITS.values()]
    assert sum(map(len, indices)) == len(set().union(*indices)) == 1000
    assert [split_of(f"urdfs:{i}") for i in (0, 699, 700, 799, 800, 999)] == ["train"] * 2 + ["val"] * 2 + ["test"] * 2
    assert split_of("/data/dexnet_kit/Amicelli_800_tex.obj") == split_of("box:0.04x0.04x0.04") == "test"


def test_robust_labels_when_asked(tiny, tmp_path):
    from grasprefine.objectives.robust import RobustConfig, estimate_robust

    robust = RobustConfig(max_samples=5, min_samples=5, batch=5)
    config = dataclasses.replace(TINY, candidates_per_object=1, grasps_per_candidate=2, robust=robust)
    build_dataset(tmp_path, ["urdfs:0"], config, seed=5, progress=False)
    shard = _shard(tmp_path, "urdfs:0")
    assert shard["robust_p"].shape == shard["robust_samples"].shape == shard["robust_success"].shape == (2,)
    expected = estimate_robust(GraspSimulator("urdfs:0"), GraspRect(*shard["rects"][1].tolist()), robust, 0)
    assert shard["robust_p"][1] == pytest.approx(expected.p) and shard["robust_samples"][1] == expected.samples == 5
    np.testing.assert_array_equal(shard["robust_success"], shard["robust_p"] >= robust.target_p)
    assert "robust_p" not in _shard(tiny[0], "urdfs:0")  # only when asked


def test_the_crop_and_the_trials_follow_the_chosen_gripper(tmp_path):
    from typer.testing import CliRunner

    from grasprefine.cli import app

    out = tmp_path / "robotiq"
    args = ["dataset", "grasps", "--world", "paper", "--out", str(out), "--urdfs", "3:4", "--candidates", "1"]
    result = CliRunner().invoke(
        app, [*args, "--grasps", "1", "--trials", "1", "--workers", "1", "--gripper", "robotiq-2f85"]
    )
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["dataset_config"]["crop"]["extent_m"] == pytest.approx(0.085 + 0.05)  # the RG2's: 0.16
    robotiq = GRIPPERS["robotiq-2f85"].config
    assert manifest["sim_config"]["gripper"] == json.loads(json.dumps(dataclasses.asdict(robotiq)))
    assert manifest["sim_config"]["mount"]["tcp_offset"] == robotiq.hand_length
