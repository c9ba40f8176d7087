"""The score task scores each distinct mesh once and writes rows for every reconstruction that shares it."""

from __future__ import annotations

import numpy as np
import trimesh

from flows.score import balanced_tasks
from scout.ids import file_sha256
from scout.metrics.registry import get_metric
from tasks.score import score_cells_of_object

METRICS = [{"metric": n, "metric_version": get_metric(n).version} for n in ("cd_l1", "iou")]


def _cell(recon_id: str, path, metrics=METRICS) -> dict:
    return {"recon_id": recon_id, "status": "ok", "mesh_uri": path.as_uri(), "mesh_sha256": file_sha256(str(path)),
            "registration": None, "metrics": metrics}


def test_reconstructions_with_one_mesh_are_registered_and_scored_once(tmp_path):
    gt_path, same_path, other_path = tmp_path / "gt.ply", tmp_path / "a.ply", tmp_path / "b.ply"
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    box.export(gt_path)
    recon = box.subdivide()
    recon.apply_transform(trimesh.transformations.rotation_matrix(0.2, [0, 0, 1]))
    recon.export(same_path)
    trimesh.creation.icosphere(radius=0.05).export(other_path)
    cells = [_cell("flash", same_path), _cell("other", other_path), _cell("surround", same_path, METRICS[:1]),
             {"recon_id": "broken", "status": "failed", "mesh_uri": None, "mesh_sha256": None, "registration": None,
              "metrics": METRICS}]
    out = score_cells_of_object({"mesh_uri": gt_path.as_uri(), "units": "m"}, cells)
    registrations = {row["recon_id"]: row for row in out["registrations"]}
    assert set(registrations) == {"flash", "surround", "other"}
    shared = {k: v for k, v in registrations["flash"].items() if k != "recon_id"}
    assert shared == {k: v for k, v in registrations["surround"].items() if k != "recon_id"}
    assert registrations["other"]["transform"] != registrations["flash"]["transform"]
    scores = {(row["recon_id"], row["metric"]): row for row in out["scores"]}
    assert set(scores) == {("flash", "cd_l1"), ("flash", "iou"), ("surround", "cd_l1"), ("other", "cd_l1"),
                           ("other", "iou"), ("broken", "cd_l1"), ("broken", "iou")}
    # computed once: the same value and the same measured seconds (a second computation would time differently)
    assert scores["flash", "cd_l1"]["value"] == scores["surround", "cd_l1"]["value"] < 0.03
    assert scores["flash", "cd_l1"]["seconds"] == scores["surround", "cd_l1"]["seconds"] > 0
    assert scores["broken", "iou"]["failed"] and not scores["flash", "iou"]["failed"]


def test_cells_sharing_a_mesh_stay_in_one_task_and_chunks_count_meshes():
    cells = [{"recon_id": f"r{i}", "status": "ok", "mesh_uri": "file:///m", "mesh_sha256": f"s{i // 2}"}
             for i in range(10)]  # 5 meshes, each shared by two reconstructions
    tasks = balanced_tasks({"a": cells}, chunk=2)
    assert [len(c) for _, c in tasks] == [4, 4, 2]
    for _, chunk in tasks:
        assert {c["mesh_sha256"] for c in chunk} == {f"s{int(c['recon_id'][1:]) // 2}" for c in chunk}
        assert len(chunk) == 2 * len({c["mesh_sha256"] for c in chunk})
    assert sorted(c["recon_id"] for _, chunk in tasks for c in chunk) == sorted(c["recon_id"] for c in cells)
