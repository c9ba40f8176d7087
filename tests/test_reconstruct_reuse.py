"""A model runs once per distinct input within an object's batch: the same viewpoint under flash and surround
lighting is one run for a geometry-only model (its row and mesh copied), two runs for a model that reads the RGB."""

from __future__ import annotations

import trimesh

from flows.pool import source_json
from scout.catalog.mesh_io import path_to_uri
from scout.ids import recon_id, view_id
from scout.reconstruct.registry import get_model
from tasks.reconstruct import reconstruct_cells_of_object
from tasks.render import render_views_of_object
from tasks.views import input_digest

GEOMETRY = ("depth", "mask", "K", "cam_to_world")


def _views(tmp_path):
    mesh = trimesh.creation.cylinder(0.04, 0.12, sections=24)
    mesh.apply_translation([0, 0, -mesh.bounds[0, 2]])
    path = tmp_path / "can.ply"
    mesh.export(path)
    obj = {"object_id": "obj_can", "dataset": "toy", "name": "can", "mesh_uri": path_to_uri(path), "units": "m"}
    cells = [{"view_id": view_id(obj["object_id"], "custom", el, 30.0, lighting, "test"), "protocol": "custom",
              "elevation": el, "azimuth": 30.0, "lighting": lighting, "renderer": "test"}
             for el in (35.0, 60.0) for lighting in ("flash", "surround")]
    views = render_views_of_object(obj, cells, str(tmp_path / "artifacts"), 48, 48, 40.0)
    return obj, {(v["elevation"], v["lighting"]): v for v in views}


def test_the_digest_is_what_the_model_reads(tmp_path):
    _, views = _views(tmp_path)
    flash, surround, other = views[(35.0, "flash")], views[(35.0, "surround")], views[(60.0, "flash")]
    assert input_digest(flash, GEOMETRY) == input_digest(surround, GEOMETRY)  # lighting changes only the RGB
    assert input_digest(flash, GEOMETRY) != input_digest(other, GEOMETRY)
    assert input_digest(flash, ("rgb", *GEOMETRY)) != input_digest(surround, ("rgb", *GEOMETRY))
    assert input_digest({**flash, "mask_uri": None}, GEOMETRY) is None  # a missing file: nothing shared
    assert input_digest(flash, ("depth", "thermal")) is None


def test_one_run_per_distinct_input_and_every_cell_its_own_row_and_file(tmp_path):
    obj, views = _views(tmp_path)
    spec = get_model("support-extrude").spec
    assert "rgb" not in spec.inputs
    cells = [{"recon_id": recon_id(v["view_id"], spec.name, spec.version), "model": spec.name,
              "model_version": spec.version, "timeout_s": 120, "inputs": list(spec.inputs),
              "source": source_json(spec), "view": v} for v in views.values()]
    rows = {r["view_id"]: r for r in reconstruct_cells_of_object(obj, cells, str(tmp_path / "artifacts"))}
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows.values())
    for el in (35.0, 60.0):
        a, b = rows[views[(el, "flash")]["view_id"]], rows[views[(el, "surround")]["view_id"]]
        assert a["mesh_sha256"] == b["mesh_sha256"] and a["mesh_uri"] != b["mesh_uri"]
        assert a["wall_s"] == b["wall_s"]  # the surround row is the flash run's, copied (a second run would differ)
    first, second = (rows[views[(el, "flash")]["view_id"]] for el in (35.0, 60.0))
    assert first["mesh_sha256"] != second["mesh_sha256"] and first["wall_s"] != second["wall_s"]

    # the same cells for a model that reads the RGB: each lighting is its own run
    rgb_cells = [{**c, "recon_id": c["recon_id"] + "_rgb", "inputs": ["rgb", *spec.inputs]} for c in cells]
    rgb_rows = {r["view_id"]: r for r in reconstruct_cells_of_object(obj, rgb_cells, str(tmp_path / "artifacts"))}
    a, b = rgb_rows[views[(35.0, "flash")]["view_id"]], rgb_rows[views[(35.0, "surround")]["view_id"]]
    assert a["wall_s"] != b["wall_s"]
