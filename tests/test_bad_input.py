"""Bad input (issue 17): each gives a clear error naming what was wrong and what to do, and loses nothing stored.
Meshes, textures, scales and layouts go through `scout datasets add` (in this process); BigBIRD calibration files
and released .npz files through their loaders. (Cost vectors and budgets: tests/test_costs.py and
tests/test_cli_inputs.py; recipes with unknown placeholders: tests/test_external.py; option ranges:
tests/test_cli_inputs.py.)"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fixtures_catalog import box_mesh, build_bigbird, build_gso, write_obj, write_texture, write_textured_obj
from warehouse import Warehouse

TABLES = ("datasets", "objects", "views", "reconstructions", "registrations", "scores", "features")


def snapshot(data_dir: Path, besides: str = "") -> dict:
    """Every row of every table (but those of dataset ``besides``)."""
    wh = Warehouse(data_dir, read_only=True)
    where = {t: " WHERE dataset <> ?" if t in ("datasets", "objects") else "" for t in TABLES}
    return {t: wh.rows(f"SELECT * EXCLUDE (created_at) FROM {t}{where[t]} ORDER BY ALL",
                       [besides] if where[t] else []) for t in TABLES}


@pytest.fixture
def stored(tmp_path, scout_cli) -> Path:
    """A warehouse that already holds a good folder dataset (what a bad input must not touch)."""
    good = tmp_path / "good"
    write_textured_obj(good / "box.obj", map_kd="box.png")
    write_texture(good / "box.png")
    data_dir = tmp_path / "data"
    code, out, err = scout_cli("--data-dir", str(data_dir), "datasets", "add", "folder", str(good), "--name", "good")
    assert code == 0 and "1 new" in out, err
    return data_dir


def broken_meshes(folder: Path) -> dict[str, str]:
    """File -> what its invalid row's error must say: truncated OBJ/STL/PLY/GLB, inf vertices, no faces, textures."""
    folder.mkdir(parents=True)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    for suffix in ("obj", "stl", "ply", "glb"):
        blob = sphere.export(file_type=suffix)
        blob = blob.encode() if isinstance(blob, str) else blob
        (folder / f"truncated_{suffix}.{suffix}").write_bytes(blob[: len(blob) // 2])
    box = box_mesh()
    vertices = box.vertices.copy()
    vertices[2] = np.inf
    write_obj(folder / "inf_vertices.obj", vertices, box.faces)
    write_obj(folder / "no_faces.obj", box.vertices, [])
    write_textured_obj(folder / "texture_missing.obj", map_kd="nowhere.png")
    write_textured_obj(folder / "texture_corrupt.obj", map_kd="corrupt.png")
    (folder / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(64))
    write_textured_obj(folder / "mtl_missing.obj", mtl_name="gone.mtl")
    (folder / "gone.mtl").unlink()
    return {"truncated_obj": "cannot read mesh", "truncated_stl": "holds no triangle geometry",
            "truncated_ply": "cannot read mesh", "truncated_glb": "cannot read mesh",
            "inf_vertices": "non-finite (NaN/inf)", "no_faces": "holds no triangle geometry",
            "texture_missing": "texture nowhere.png named by", "texture_corrupt": "is not a readable image",
            "mtl_missing": "names material file gone.mtl, which does not exist"}


def test_broken_meshes_and_textures_are_invalid_rows_with_reasons_and_nothing_stored_changes(stored, scout_cli,
                                                                                              tmp_path):
    expected = broken_meshes(tmp_path / "broken")
    before = snapshot(stored)
    code, out, _ = scout_cli("--data-dir", str(stored), "datasets", "add", "folder", str(tmp_path / "broken"),
                             "--name", "broken")
    assert code == 0 and f"{len(expected)} invalid" in out
    wh = Warehouse(stored, read_only=True)
    rows = dict(wh.rows("SELECT name, error FROM objects WHERE dataset = 'broken' AND NOT valid"))
    assert set(rows) == set(expected)
    for name, reason in expected.items():
        assert reason in rows[name] and name.split("_")[0] in rows[name], (name, rows[name])
        assert f"invalid {name}: " in out
    assert snapshot(stored, besides="broken") == before


def test_an_absurd_scale_names_the_units_to_pass_and_passing_them_fixes_the_row(stored, scout_cli, tmp_path):
    folder = tmp_path / "in_mm"
    write_textured_obj(folder / "box_mm.obj", box_mesh((80.0, 60.0, 120.0), (0.0, 0.0)), map_kd="t.png")
    write_texture(folder / "t.png")
    args = ("--data-dir", str(stored), "datasets", "add", "folder", str(folder), "--name", "mm")
    code, out, _ = scout_cli(*args)
    assert code == 0 and "absurd scale" in out and "add the folder again with --units mm" in out, out
    code, out, _ = scout_cli(*args, "--units", "mm")
    assert code == 0 and "1 replaced" in out and "its file or units changed; row replaced" in out, out
    (valid, units, radius), = Warehouse(stored, read_only=True).rows(
        "SELECT valid, units, bounding_radius FROM objects WHERE dataset = 'mm'")
    assert valid and units == "mm" and radius == pytest.approx(0.5 * np.sqrt(0.08**2 + 0.06**2 + 0.12**2))


def _derived_rows(wh: Warehouse, object_id: str) -> None:
    """A view, two reconstructions with a registration and scores, and features of the view, for ``object_id``."""
    view = f"view_{object_id}"
    wh.insert_many({
        "views": [{"view_id": view, "object_id": object_id, "protocol": "gso15", "lighting": "flash",
                   "renderer": "r1"}],
        "reconstructions": [{"recon_id": f"rec_{object_id}_{m}", "view_id": view, "object_id": object_id,
                             "model": m, "model_version": "1", "status": "ok"} for m in ("lathe", "superquadric")],
        "registrations": [{"recon_id": f"rec_{object_id}_lathe", "method": "icp", "method_version": "1"}],
        "scores": [{"recon_id": f"rec_{object_id}_{m}", "metric": "dcd", "metric_version": "1", "value": 0.5,
                    "failed": False} for m in ("lathe", "superquadric")],
        "features": [{"view_id": view, "extractor": "handcrafted", "extractor_version": "1", "dim": 2,
                      "vector": [0.0, 1.0]}],
    })


def test_a_fixed_mesh_replaces_its_invalid_row_and_a_changed_one_drops_what_its_old_mesh_made(stored, scout_cli,
                                                                                              tmp_path):
    """The issue's finding: re-adding a fixed mesh reported it valid but left the stored row invalid."""
    folder = tmp_path / "shop"
    (folder).mkdir()
    (folder / "mug.obj").write_bytes(b"v 0 0 0\nf 1 1")  # broken
    write_textured_obj(folder / "plate.obj", map_kd="t.png")
    write_texture(folder / "t.png")
    args = ("--data-dir", str(stored), "datasets", "add", "folder", str(folder), "--name", "shop")
    assert "1 invalid" in scout_cli(*args)[1]
    write_textured_obj(folder / "mug.obj", map_kd="t.png")  # fixed
    code, out, _ = scout_cli(*args)
    assert code == 0 and "1 replaced, 0 invalid" in out, out
    wh = Warehouse(stored)
    ids = dict(wh.rows("SELECT name, object_id FROM objects WHERE dataset = 'shop' AND valid"))
    assert set(ids) == {"mug", "plate"}  # the stored row is the fixed one now

    for object_id in ids.values():
        _derived_rows(wh, object_id)
    write_textured_obj(folder / "mug.obj", box_mesh((0.09, 0.09, 0.11), (0.0, 0.0)), map_kd="t.png")  # remodelled
    code, out, _ = scout_cli(*args)
    assert code == 0 and "mug: its mesh changed; row replaced and the old mesh's 2 scores, 1 registrations, " \
                          "2 reconstructions, 1 features, 1 views dropped" in out, out
    left = {t: dict(wh.rows(f"SELECT o.name, count(*) FROM {t} x JOIN objects o ON o.object_id = x.object_id "
                            "GROUP BY 1")) for t in ("views", "reconstructions")}
    assert left == {"views": {"plate": 1}, "reconstructions": {"plate": 2}}  # the unchanged object keeps its rows
    assert wh.rows("SELECT count(*) FROM scores") == [(2,)] and wh.rows("SELECT count(*) FROM features") == [(1,)]
    from scout.ids import file_sha256

    assert wh.rows("SELECT mesh_sha256 FROM objects WHERE name = 'mug'") == [(file_sha256(str(folder / "mug.obj")),)]


@pytest.mark.parametrize("source, build, needles", [
    ("gso", lambda p: write_textured_obj(p / "box.obj"), ("no GSO object folders", "meshes/model.obj")),
    ("ycb", lambda p: build_gso(p, {"Shoe": "Shoe"}), ("no YCB object", "google_16k")),
    ("bigbird", lambda p: write_textured_obj(p / "box.obj"), ("no BigBIRD object folders", "calibration.h5")),
    ("folder", lambda p: p.mkdir(parents=True), ("no mesh files in",)),
    ("folder", lambda p: p.write_text("a file"), ("is not a folder",)),
])
def test_wrong_layouts_are_one_line_and_store_nothing(stored, scout_cli, tmp_path, source, build, needles):
    target = tmp_path / "wrong"
    build(target)
    before = snapshot(stored)
    code, out, err = scout_cli("--data-dir", str(stored), "datasets", "add", source, str(target), "--name", "wrong")
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (code, out, err)
    assert all(n in lines[0] for n in needles), lines[0]
    assert snapshot(stored) == before


@pytest.mark.parametrize("damage, needles", [
    (lambda f: _drop_key(f / "calibration.h5", "NP3_rgb_K"), ("calibration.h5 has no /NP3_rgb_K",)),
    (lambda f: _drop_key(f / "poses" / "NP5_90_pose.h5", "H_table_from_reference_camera"),
     ("NP5_90_pose.h5 has no /H_table_from_reference_camera",)),
    (lambda f: (f / "poses" / "NP5_3_pose.h5").write_bytes(b"not hdf5"), ("not readable HDF5",)),
    (lambda f: (f / "calibration.h5").unlink(), ("calibration.h5 does not exist",)),
])
def test_bigbird_h5_files_with_missing_keys_make_the_object_invalid_when_added(tmp_path, damage, needles):
    from scout.catalog.bigbird import bigbird_records

    build_bigbird(tmp_path / "bb", name="toy_box", angles=(0, 3, 90))
    damage(tmp_path / "bb" / "toy_box")
    (record,) = bigbird_records(tmp_path / "bb")
    assert not record.valid and all(n in record.error for n in needles), record.error


def _drop_key(path: Path, key: str) -> None:
    import h5py

    with h5py.File(path, "a") as fh:
        del fh[key]


def _release(n_objects: int = 3) -> dict[str, np.ndarray]:
    names = [f"00{o}_thing{s}" for o in range(n_objects) for s in ("_flash2", "_surround2")]
    rng = np.random.default_rng(0)
    return {"y_all": rng.random((len(names), 4)), "all_embeddings": rng.random((len(names), 8)).astype(np.float32),
            "all_metadata": np.array(names)}


@pytest.mark.parametrize("metric, change, needles", [
    ("iou", lambda a: a["y_all"].__setitem__((2, 1), -93.0), ("outside iou's range [0, 1]", "row 2", "=-93")),
    ("dcd", lambda a: a["y_all"].__setitem__((0, 3), 1.5), ("outside dcd's range [0, 1]",)),
    ("cd_l1", lambda a: a["y_all"].__setitem__((1, 0), -0.01), ("outside cd_l1's range [0, 2]",)),
    ("dcd", lambda a: a.pop("y_all"), ("'y_all' is missing",)),
    ("dcd", lambda a: a.update(all_embeddings=a["all_embeddings"][:, None]), ("all_embeddings",)),
    ("dcd", lambda a: a.update(all_metadata=a["all_metadata"].astype(object)), ("pickle",)),
])
def test_bad_npz_files_import_nothing(stored, tmp_path, metric, change, needles):
    from scout.errors import InvalidInputError
    from warehouse.npz.io import import_npz

    arrays = _release()
    change(arrays)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    before = snapshot(stored)
    with pytest.raises(InvalidInputError) as raised:
        import_npz(Warehouse(stored), path, "released", metric)
    assert all(n in str(raised.value) for n in needles) and str(path) in str(raised.value), str(raised.value)
    assert snapshot(stored) == before
    shutil.rmtree(tmp_path / "unused", ignore_errors=True)
