"""Mesh validation: every kind of bad input gives an invalid record with its reason; unsafe names are refused."""

from __future__ import annotations

import math

import miniball
import numpy as np
import pytest
import trimesh

from fixtures_catalog import BOX_EXTENTS, box_mesh, write_bad_meshes, write_textured_obj, write_texture
from scout.catalog.mesh_io import path_to_uri
from scout.catalog.validate import (MAX_BOUNDING_RADIUS_M, MIN_BOUNDING_RADIUS_M, bounding_sphere,
                                    check_limit, inspect_mesh, make_record, record_from_disk)
from scout.errors import InvalidInputError, UnsafeNameError
from scout.ids import file_sha256


def test_valid_textured_box_fills_every_field(tmp_path):
    obj = write_textured_obj(tmp_path / "box" / "model.obj")
    png = write_texture(tmp_path / "box" / "texture.png")
    record = make_record("d", "box", "Package", obj, texture_path=png, source_meta={"k": 1})
    assert record.valid and record.error is None
    assert record.mesh_uri == path_to_uri(obj) and record.mesh_uri.startswith("file:///")
    assert record.texture_uri == path_to_uri(png)
    assert record.mesh_sha256 == file_sha256(str(obj))
    assert (record.n_vertices, record.n_faces, record.watertight) == (8, 12, True)
    assert record.bounding_radius == pytest.approx(0.5 * math.sqrt(sum(e * e for e in BOX_EXTENTS)), rel=1e-9)
    assert record.source_meta == {"k": 1}


def test_units_scale_the_radius_into_metres(tmp_path):
    mesh = box_mesh((80.0, 60.0, 120.0), (0.0, 0.0))  # the same box written in millimetres
    path = tmp_path / "box_mm.stl"
    mesh.export(path)
    record = make_record("d", "box_mm", "Package", path, units="mm")
    assert record.valid and record.bounding_radius == pytest.approx(0.5 * math.sqrt(0.08**2 + 0.06**2 + 0.12**2))
    assert not make_record("d", "box_mm", "Package", path, units="m").valid  # 78 m radius: absurd


@pytest.mark.parametrize("name", ["../evil", "a/b", "", ".hidden", "with space", "x" * 129])
def test_unsafe_names_are_refused(tmp_path, name):
    obj = write_textured_obj(tmp_path / "m.obj")
    with pytest.raises(UnsafeNameError):
        make_record("d", name, "c", obj)
    with pytest.raises(UnsafeNameError):
        make_record(name, "ok", "c", obj)


def test_record_from_disk_turns_an_unsafe_name_into_an_invalid_record(tmp_path):
    obj = write_textured_obj(tmp_path / "m.obj")
    write_texture(tmp_path / "texture.png")  # the texture its MTL names
    record = record_from_disk("d", "../evil", "c", obj)
    assert not record.valid and "not a safe path component" in record.error
    assert record.name.startswith("unsafe-") and record.source_meta["unsafe_name"] == "../evil"
    assert record_from_disk("d", "../evil", "c", obj).object_id == record.object_id  # deterministic
    folded = record_from_disk("d", "Pokémon_Yellow", "c", obj)
    assert folded.valid and folded.name == "Pokemon_Yellow" and folded.source_meta["source_name"] == "Pokémon_Yellow"
    with pytest.raises(UnsafeNameError):
        record_from_disk("../d", "fine", "c", obj)


def test_each_bad_mesh_gives_an_invalid_record_with_its_reason(tmp_path):
    expected = write_bad_meshes(tmp_path)
    for file_name, reason in expected.items():
        record = make_record("d", file_name.replace(".", "_"), "c", tmp_path / file_name)
        assert not record.valid, file_name
        assert reason in record.error, (file_name, record.error)
    km = make_record("d", "km", "c", tmp_path / "kilometre.obj")
    assert km.n_faces == 12 and km.bounding_radius > MAX_BOUNDING_RADIUS_M  # measured even though invalid


def test_missing_mesh_and_missing_texture(tmp_path):
    missing = make_record("d", "gone", "c", tmp_path / "gone.obj")
    assert not missing.valid and "does not exist" in missing.error and missing.mesh_sha256 == ""
    obj = write_textured_obj(tmp_path / "m.obj")
    no_texture = make_record("d", "m", "c", obj, texture_path=tmp_path / "texture.png")
    assert not no_texture.valid and no_texture.error.startswith("missing texture")
    assert no_texture.mesh_sha256 == file_sha256(str(obj))


def test_texture_on_a_mesh_without_uvs_is_invalid(tmp_path):
    path = tmp_path / "plain.stl"
    box_mesh().export(path)
    record = make_record("d", "plain", "c", path, texture_path=write_texture(tmp_path / "t.png"))
    assert not record.valid and "UV" in record.error


def test_inspect_mesh_reports_the_radius_bounds_and_merges_seams():
    box = box_mesh()
    split = trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(36).reshape(12, 3), process=False)
    report = inspect_mesh(split)
    assert (report.n_vertices, report.n_faces, report.watertight, report.problems) == (8, 12, True, ())
    assert MIN_BOUNDING_RADIUS_M == 0.005 and MAX_BOUNDING_RADIUS_M == 5.0
    assert inspect_mesh(trimesh.Trimesh()).problems[0].startswith("empty mesh")


def test_bounding_sphere_matches_miniball_on_all_points():
    rng = np.random.default_rng(3)
    for points in (rng.normal(size=(400, 3)) * [1.0, 2.0, 0.5], trimesh.creation.icosphere(2).vertices,
                   np.repeat(trimesh.creation.box((1, 2, 3)).vertices, 3, axis=0)):
        centre, radius = bounding_sphere(points)
        ref_centre, ref_r2 = miniball.get_bounding_ball(np.unique(points, axis=0), rng=np.random.default_rng(0))
        assert radius == pytest.approx(math.sqrt(ref_r2), rel=1e-6)
        assert np.allclose(centre, ref_centre, atol=1e-6)
        assert np.linalg.norm(points - centre, axis=1).max() <= radius * (1 + 1e-9)


def test_check_limit():
    assert check_limit(None) is None and check_limit(0) == 0 and check_limit(3) == 3
    for bad in (-1, 1.5, True):
        with pytest.raises(InvalidInputError):
            check_limit(bad)
