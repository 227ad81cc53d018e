"""The depth-sensor model: depth-squared noise, quantisation, missing pixels at edges, seeding; and the labeller
segmenting and proposing candidates on the noisy image of simulated objects."""

from __future__ import annotations

import numpy as np
import pytest

from grasprefine.labeling import label_image
from grasprefine.objects import seed_key
from grasprefine.sensing import DepthSensorConfig, apply_depth_sensor, depth_edges, occlusion_shadow
from grasprefine.sim import GraspSimulator, SimConfig
from grasprefine.types import CameraModel

CAMERA = CameraModel.from_fovy(640, 480, 45.0, (0.0, 0.0, 0.7))
REALISTIC = DepthSensorConfig.realistic()


def _step_scene() -> np.ndarray:
    """A table at 0.7 m with a 10 cm tall block (columns 250–389)."""
    depth = np.full((480, 640), 0.7)
    depth[180:300, 250:390] = 0.6
    return depth


def test_sensor_off_passes_depth_through():
    depth = _step_scene()
    out = apply_depth_sensor(depth, CAMERA, DepthSensorConfig.ideal(), np.random.default_rng(0))
    assert out.dtype == np.float32 and np.array_equal(out, depth.astype(np.float32))


def test_noise_grows_with_depth_squared_and_is_a_few_millimetres_at_70_cm():
    assert REALISTIC.sigma_m(0.7) == pytest.approx(0.0022, abs=3e-4)
    assert REALISTIC.sigma_m(1.4) / REALISTIC.sigma_m(0.7) == pytest.approx(4.0)
    config = REALISTIC.without_dropout()
    for z in (0.5, 1.0):
        noisy = apply_depth_sensor(np.full((400, 400), z), CAMERA, config, np.random.default_rng(1))
        assert np.std(noisy - z) == pytest.approx(config.sigma_m(z), rel=0.05)


def test_quantised_to_whole_millimetres():
    noisy = apply_depth_sensor(_step_scene(), CAMERA, REALISTIC, np.random.default_rng(2))
    valid = noisy[np.isfinite(noisy)].astype(np.float64)
    assert np.allclose(valid * 1000.0, np.round(valid * 1000.0), atol=1e-3)


def test_missing_pixels_sit_at_depth_edges_and_the_stereo_shadow():
    depth = _step_scene()
    noisy = apply_depth_sensor(
        depth, CAMERA, DepthSensorConfig(enabled=True, random_dropout=0.0), np.random.default_rng(3)
    )
    missing = np.isnan(noisy)
    near_edge = depth_edges(depth, 0.005) | occlusion_shadow(depth, CAMERA.fx * REALISTIC.baseline_m)
    assert missing.any() and not (missing & ~near_edge).any()
    # The shadow: f·b·(1/0.6 − 1/0.7) ≈ 6.9 px of table left of the block are hidden from the second imager.
    width = CAMERA.fx * REALISTIC.baseline_m * (1 / 0.6 - 1 / 0.7)
    shadow = occlusion_shadow(depth, CAMERA.fx * REALISTIC.baseline_m)[240]
    assert np.flatnonzero(shadow).tolist() == list(range(250 - int(width), 250))  # the 6 whole pixels
    assert not shadow[390:].any()


def test_same_seed_same_image_other_seed_other_image():
    depth = _step_scene()
    a = apply_depth_sensor(depth, CAMERA, REALISTIC, np.random.default_rng(7))
    b = apply_depth_sensor(depth, CAMERA, REALISTIC, np.random.default_rng(7))
    c = apply_depth_sensor(depth, CAMERA, REALISTIC, np.random.default_rng(8))
    assert np.array_equal(a, b, equal_nan=True) and not np.array_equal(a, c, equal_nan=True)


BLOCK_URDF = """<?xml version="1.0"?>
<robot name="block"><link name="base">
  <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <collision><geometry><box size="0.05 0.03 0.02"/></geometry></collision>
</link></robot>
"""


def test_one_file_named_from_two_folders_is_sensed_alike_and_another_file_is_not(tmp_path, monkeypatch):
    # The noise is seeded by the file's name, not by how its path is spelled: a user's documented command run
    # from another folder or machine sees the same image.
    for folder, name in (("a", "block.urdf"), ("b/c", "block.urdf"), ("a", "brick.urdf")):
        (tmp_path / folder).mkdir(parents=True, exist_ok=True)
        (tmp_path / folder / name).write_text(BLOCK_URDF)
    monkeypatch.chdir(tmp_path)
    config = SimConfig(world="realistic")
    relative = GraspSimulator("a/block.urdf", config).sensed_depth(0)
    absolute = GraspSimulator(str(tmp_path / "b" / "c" / "block.urdf"), config).sensed_depth(0)
    other = GraspSimulator("a/brick.urdf", config).sensed_depth(0)
    assert np.array_equal(relative, absolute, equal_nan=True)
    assert not np.array_equal(relative, other, equal_nan=True)
    assert seed_key("../kit/mug.obj") == seed_key("/home/me/kit/mug.obj") == "mug.obj"
    assert seed_key("urdfs:3") == "urdfs:3" and seed_key("box:0.1x0.1x0.1") == "box:0.1x0.1x0.1"


@pytest.fixture(scope="module")
def scenes() -> dict[str, GraspSimulator]:
    return {
        spec: GraspSimulator(spec)
        for spec in ("box:0.04x0.04x0.04", "box:0.2x0.03x0.03", "urdfs:0", "urdfs:1", "urdfs:20")
    }


@pytest.mark.parametrize("spec", ["box:0.04x0.04x0.04", "box:0.2x0.03x0.03", "urdfs:0", "urdfs:1", "urdfs:20"])
def test_labeller_segments_and_proposes_on_noisy_depth(scenes, spec):
    sim = scenes[spec]
    gripper = sim.config.gripper
    exact = label_image(sim.image.depth, sim.camera, gripper.max_opening, gripper.pad_size)
    for seed in (0, 1):
        depth = apply_depth_sensor(sim.image.depth, sim.camera, REALISTIC, np.random.default_rng(seed))
        assert np.isnan(depth).any()
        noisy = label_image(depth, sim.camera, gripper.max_opening, gripper.pad_size)
        truth = sim.image.mask
        assert (noisy.mask & truth).sum() / (noisy.mask | truth).sum() > 0.95
        assert noisy.jaw.max_opening_px == pytest.approx(exact.jaw.max_opening_px, rel=0.01)
        assert noisy.candidates, noisy.reason
        # Most noisy candidates are close to an exact one (6 px, 10°).
        close = [
            any(
                np.hypot(c.rect.x - e.rect.x, c.rect.y - e.rect.y) < 6
                and abs((c.rect.theta - e.rect.theta + 90) % 180 - 90) < 10
                for e in exact.candidates
            )
            for c in noisy.candidates
        ]
        assert np.mean(close) >= 0.6
    # The labeller is deterministic on a given noisy image.
    again = label_image(depth, sim.camera, gripper.max_opening, gripper.pad_size)
    assert [c.to_dict() for c in again.candidates] == [c.to_dict() for c in noisy.candidates]
