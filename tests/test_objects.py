"""Loading objects from specification strings, and clear errors for every kind of bad input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from helpers import dexnet_meshes

from grasprefine.objects import DecompositionConfig, MaterialDefaults, ObjectConfig, load_object
from grasprefine.types import ObjectError

FAST_COACD = ObjectConfig(decomposition=DecompositionConfig(preprocess_resolution=30, mcts_iterations=30))


def test_box_has_analytic_mass_properties():
    box = load_object("box:0.04x0.02x0.01")
    props = box.mass_properties()
    assert props.mass == pytest.approx(500.0 * 0.04 * 0.02 * 0.01)
    assert props.com == pytest.approx([0, 0, 0], abs=1e-12)
    expected = props.mass / 12.0 * np.array([0.02**2 + 0.01**2, 0.04**2 + 0.01**2, 0.04**2 + 0.02**2])
    assert np.diag(props.inertia) == pytest.approx(expected)


def test_cylinder_is_upright():
    cylinder = load_object("cylinder:0.02x0.1")
    assert cylinder.extent() == pytest.approx([0.04, 0.04, 0.1], abs=1e-9)


def test_urdf_object_uses_its_convex_pieces_scale_and_mass():
    obj = load_object("urdfs:0")
    assert len(obj.pieces) == 5  # the file's five "o convex_K" groups
    assert obj.mass_kg == pytest.approx(0.1)
    assert obj.material.friction == 1.0 and obj.material.friction_source.startswith("urdf: ")
    assert 0.02 < obj.extent().max() < 0.2  # scale 0.015 applied: centimetres, not metres
    inertia = obj.mass_properties().inertia
    assert np.all(np.linalg.eigvalsh(inertia) > 0) and np.trace(inertia) < 1e-2  # not the URDF's (1, 1, 1)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("urdfs:168", "non-finite"),
        ("urdfs:1000", "integer in 0…999"),
        ("urdfs:abc", "integer"),
        ("box:0.1x0.1", "box:LxWxH"),
        ("box:0.1x-0.1x0.1", "positive"),
        ("cylinder:0.1", "cylinder:RxH"),
        ("box:10x0.1x0.1", "10 m across"),
        ("sphere:0.1", "not a URDF or mesh path nor a known source"),
        ("box:0.1x0.1x0.0001", "degenerate"),
    ],
)
def test_bad_specifications_name_the_object_and_problem(spec, message):
    with pytest.raises(ObjectError, match=message) as error:
        load_object(spec)
    assert spec in str(error.value)


def test_missing_file(tmp_path):
    path = tmp_path / "nothing.obj"
    with pytest.raises(ObjectError, match="no such file") as error:
        load_object(str(path))
    assert str(path) in str(error.value)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(ObjectError, match="empty"):
        load_object(str(path))


def test_non_mesh_file(tmp_path):
    path = tmp_path / "notes.obj"
    path.write_text("these are not vertices\njust words\n")
    with pytest.raises(ObjectError, match=r"no triangles|cannot be read"):
        load_object(str(path))


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "mesh.dae"
    path.write_text("<xml/>")
    with pytest.raises(ObjectError, match="unsupported mesh type"):
        load_object(str(path))


def test_mesh_in_millimetres_is_rejected_as_too_big(tmp_path):
    path = tmp_path / "big.stl"
    trimesh.creation.box([40.0, 40.0, 10000.0]).export(path)
    with pytest.raises(ObjectError, match="across"):
        load_object(str(path))


def test_flat_mesh_is_degenerate(tmp_path):
    path = tmp_path / "sheet.obj"
    path.write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0.05 0.05 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(ObjectError, match="degenerate"):
        load_object(str(path))


def test_nan_vertices_in_a_mesh_file(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv nan 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 3 4\nf 1 2 4\nf 2 3 4\n")
    with pytest.raises(ObjectError, match="non-finite"):
        load_object(str(path))


def test_concave_mesh_is_decomposed_and_cached(tmp_path, capsys):
    arm = trimesh.creation.box([0.08, 0.02, 0.03])
    leg = trimesh.creation.box([0.02, 0.06, 0.03])
    leg.apply_translation([0.03, 0.04, 0.0])
    path = tmp_path / "ell.stl"
    trimesh.util.concatenate([arm, leg]).export(path)
    config = ObjectConfig(decomposition=FAST_COACD.decomposition, cache_dir=tmp_path / "cache")
    first = load_object(str(path), config)
    cached = list((tmp_path / "cache" / "coacd").glob("*.npz"))
    assert len(first.pieces) >= 2 and len(cached) == 1
    announced = capsys.readouterr().err
    assert str(path) in announced and "convex decomposition" in announced and str(tmp_path / "cache") in announced
    assert "\r" not in announced and announced.count("\n") == 2  # off a terminal: its start and its end
    assert announced.splitlines()[1].endswith(" s") and ": done in " in announced.splitlines()[1]
    second = load_object(str(path), config)
    assert capsys.readouterr().err == ""  # a cached decomposition is silent
    assert all(np.array_equal(a, b) for a, b in zip(first.pieces, second.pieces, strict=True))
    other = ObjectConfig(
        decomposition=DecompositionConfig(threshold=0.2, preprocess_resolution=30, mcts_iterations=30),
        cache_dir=tmp_path / "cache",
    )
    load_object(str(path), other)
    assert len(list((tmp_path / "cache" / "coacd").glob("*.npz"))) == 2  # settings are part of the key


@pytest.mark.skipif(not dexnet_meshes(), reason="../shared/datasets/dexnet_kit is not beside the project")
def test_dexnet_kit_mesh_loads_in_metres():
    obj = load_object(str(dexnet_meshes()[0]), FAST_COACD)
    assert 0.01 < obj.extent().max() < 0.3


def test_default_materials_keep_the_ideal_numbers_and_record_their_source():
    box = load_object("box:0.04x0.02x0.01")
    assert box.material.mass_kg == 500.0 * (0.04 * 0.02 * 0.01)  # density × volume, as before
    assert box.material.friction_triple() == (1.0, 0.005, 0.0001)
    assert all(source.startswith("default: paper world") for source in box.material.sources().values())
    household = load_object("box:0.04x0.02x0.01", ObjectConfig(materials=MaterialDefaults.household()))
    assert household.material.mass_kg == pytest.approx(1000.0 * 0.04 * 0.02 * 0.01)
    assert household.material.friction == 0.5 and "Mahler et al." in household.material.friction_source
    dense = load_object("box:0.04x0.02x0.01", ObjectConfig(density=2000.0))
    assert dense.material.mass_source == "default: ObjectConfig.density"


@pytest.mark.parametrize("field", ["density_kg_m3", "friction"])
def test_material_defaults_refuse_non_positive_values(field):
    with pytest.raises(ValueError, match=field):
        MaterialDefaults(**{field: 0.0})
