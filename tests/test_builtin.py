"""The built-in procedural household set: determinism, coverage, variety, geometry, textures, files."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scout.catalog.builtin import BUILTIN_CATEGORIES, generate_builtin, write_builtin
from scout.catalog.mesh_io import load_object_mesh
from scout.errors import InvalidInputError
from scout.ids import check_safe_name


@pytest.fixture(scope="module")
def objects():
    return generate_builtin(24, seed=0)


def welded(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh with texture-seam vertices joined by position (how validation judges topology)."""
    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    merged.merge_vertices()
    return merged


def texture_array(mesh: trimesh.Trimesh) -> np.ndarray:
    return np.asarray(mesh.visual.material.image.convert("RGB"))


def test_same_seed_same_objects_and_prefix_stable(objects):
    again = generate_builtin(2, seed=0)  # a shorter run gives the same first objects
    for a, b in zip(again, objects[:2]):
        assert a.name == b.name and a.category == b.category
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
        np.testing.assert_array_equal(a.mesh.visual.uv, b.mesh.visual.uv)
        assert texture_array(a.mesh).tobytes() == texture_array(b.mesh).tobytes()


def test_different_seed_different_objects(objects):
    other = generate_builtin(2, seed=1)
    for a, b in zip(other, objects[:2]):
        assert a.name == b.name  # same slot, same kind ...
        same_shape = a.mesh.vertices.shape == b.mesh.vertices.shape and np.allclose(a.mesh.vertices, b.mesh.vertices)
        assert not same_shape  # ... but other proportions
        assert texture_array(a.mesh).tobytes() != texture_array(b.mesh).tobytes()


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidInputError):
        generate_builtin(-1)
    with pytest.raises(InvalidInputError):
        generate_builtin(2, seed=-3)


def test_categories_round_robin_and_names(objects):
    counts = Counter(o.category for o in objects)
    assert set(counts) == set(BUILTIN_CATEGORIES)
    assert set(counts.values()) == {3}
    assert [o.category for o in objects[:8]] == list(BUILTIN_CATEGORIES)
    names = [o.name for o in objects]
    assert len(set(names)) == len(names)
    assert all(check_safe_name(n) == n for n in names)


def test_each_category_shows_variety(objects):
    by_category = {c: [o for o in objects if o.category == c] for c in BUILTIN_CATEGORIES}
    for category, members in by_category.items():
        for a, b in itertools.combinations(members, 2):  # another kind, or other proportions
            ea, eb = np.sort(a.mesh.extents), np.sort(b.mesh.extents)
            differ = a.kind != b.kind or np.max(np.abs(ea - eb) / np.maximum(ea, eb)) > 0.1
            assert differ, f"{a.name} and {b.name} look alike"
    cans = [o.mesh.extents for o in by_category["Can"]]
    aspect = [e[2] / e[0] for e in cans]
    assert max(aspect) / min(aspect) > 2.0  # tall soda can vs flat tuna can
    diameters = [o.mesh.extents.max() for o in by_category["Ball"]]
    assert max(diameters) / min(diameters) > 2.0
    for category in ("Fruit", "Kitchenware", "Tool", "Toy", "Ball"):
        assert len({o.kind for o in by_category[category]}) == 3


def test_geometry_rests_on_ground_and_is_plausible(objects):
    for o in objects:
        mesh = o.mesh
        lo, hi = mesh.bounds
        assert np.isfinite(mesh.vertices).all(), o.name
        assert abs(lo[2]) < 1e-9, o.name
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-6), o.name
        assert 0.03 <= mesh.extents.max() <= 0.4, (o.name, mesh.extents)
        assert mesh.extents.min() >= 0.002, (o.name, mesh.extents)
        assert 2000 <= len(mesh.faces) <= 30000, (o.name, len(mesh.faces))
        closed = welded(mesh)
        assert closed.is_watertight and closed.is_winding_consistent, o.name
        assert closed.volume > 0, o.name
        assert len(closed.split(only_watertight=False)) == 1, f"{o.name} is not one solid"
    sizes = {o.category: [] for o in objects}
    for o in objects:
        sizes[o.category].append(o.mesh.extents)
    assert all(0.04 <= min(e[0], e[1]) <= 0.12 for e in sizes["Can"])
    assert all(0.04 <= e.max() <= 0.22 for e in sizes["Ball"])


def test_mug_and_bowl_are_concave(objects):
    for o in objects:
        if o.kind in ("mug", "bowl"):
            solid = welded(o.mesh)
            assert solid.volume < 0.5 * solid.convex_hull.volume, o.name


def test_textures_vary_and_are_not_a_repeated_tile(objects):
    for o in objects:
        mesh = o.mesh
        assert isinstance(mesh.visual, trimesh.visual.TextureVisuals)
        uv = mesh.visual.uv
        assert uv.shape == (len(mesh.vertices), 2) and uv.min() >= 0.0 and uv.max() <= 1.0
        image = texture_array(mesh).astype(float)
        assert image.std() > 5.0, o.name
        # every face has its own patch of the image: charts never overlap, so their areas sum to <= 1
        corners = uv[mesh.faces]
        d1, d2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
        uv_area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum()
        assert 0.1 < uv_area <= 1.0 + 1e-6, (o.name, uv_area)
        h, w = image.shape[:2]
        tiles = [image[r * h // 4:(r + 1) * h // 4, c * w // 4:(c + 1) * w // 4] for r in range(4) for c in range(4)]
        tiles = [t[: min(x.shape[0] for x in tiles), : min(x.shape[1] for x in tiles)] for t in tiles]
        printed = [t for t in tiles if t.std(axis=(0, 1)).max() > 2.0]  # skip the atlas's flat filler
        assert len(printed) >= 4, o.name
        closest = min(np.abs(a - b).mean() for a, b in itertools.combinations(printed, 2))
        assert closest > 0.25, f"{o.name}: two texture tiles are identical"


def test_write_builtin_files_load_back_textured_and_idempotent(tmp_path: Path, objects):
    records = write_builtin(tmp_path, n_objects=3, seed=0)
    assert [r.name for r in records] == [o.name for o in objects[:3]]
    for record, obj in zip(records, objects):
        assert record.valid, record.error
        assert record.watertight and record.category == obj.category and record.dataset == "builtin"
        assert record.source_meta["seed"] == 0 and record.texture_uri is not None
        loaded = load_object_mesh(record.mesh_uri, record.texture_uri)
        assert isinstance(loaded, trimesh.Trimesh) and isinstance(loaded.visual, trimesh.visual.TextureVisuals)
        assert loaded.visual.uv.shape == (len(loaded.vertices), 2)
        assert loaded.faces.shape == obj.mesh.faces.shape and loaded.vertices.shape == obj.mesh.vertices.shape
        np.testing.assert_allclose(loaded.vertices, obj.mesh.vertices, atol=1e-6)
        np.testing.assert_array_equal(np.asarray(loaded.visual.material.image.convert("RGB")),
                                      texture_array(obj.mesh))
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    assert len(stamps) == 9  # obj + mtl + png per object, no temp files left behind
    again = write_builtin(tmp_path, n_objects=3, seed=0)
    assert again == records
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()} == stamps


def test_preview_sheet_renders_objects_and_leaves_the_process_renderer_working(objects):
    from scout.catalog.procedural.preview import preview_sheet
    from scout.render.backend import ObjectRenderer
    from scout.render.camera import ViewSpec

    spec = ViewSpec("custom", 45.0, 30.0, "flash")
    with ObjectRenderer(objects[0].mesh, 48, 48) as renderer:
        before = renderer.render_view(spec).rgb
    sheet = preview_sheet([(o.name, o.mesh) for o in objects[:2]], tile=64, columns=2)
    assert sheet.shape == (64, 128, 3)
    background = np.array([237, 237, 237])
    assert (np.abs(sheet.astype(int) - background).sum(axis=2) > 30).mean() > 0.1
    # the sheet shares the process's GL context: rendering a view afterwards works and gives the same image
    # (a renderer of its own terminated the process's EGL display on delete: EGL_BAD_DISPLAY here)
    with ObjectRenderer(objects[0].mesh, 48, 48) as renderer:
        np.testing.assert_array_equal(renderer.render_view(spec).rgb, before)


def test_catalog_stage_skips_a_current_builtin_set_and_regenerates_a_changed_one(tmp_path):
    from flows.catalog import add_dataset
    from warehouse import Warehouse

    wh = Warehouse(tmp_path / "data")
    assert add_dataset(wh, "builtin", objects=3)["added"] == 3
    folder = wh.artifacts_dir / "meshes" / "builtin"
    stamps = {p: p.stat().st_mtime_ns for p in folder.rglob("mesh.obj")}
    assert add_dataset(wh, "builtin", objects=3)["added"] == 0
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("mesh.obj")} == stamps  # not regenerated
    assert add_dataset(wh, "builtin", objects=4)["added"] == 1  # a larger set adds only the new object
    damaged = sorted(stamps)[0]
    original = damaged.read_bytes()
    damaged.write_text("o broken\n")  # a changed file is noticed (sha256) and rewritten
    assert add_dataset(wh, "builtin", objects=4)["added"] == 0
    assert damaged.read_bytes() == original
    with pytest.raises(InvalidInputError, match="seed 0, not 1"):
        add_dataset(wh, "builtin", objects=4, seed=1)
