"""Register and score every missing (reconstruction, metric) cell of one object; return the rows.

The ground truth loads and is prepared once per object (its normalization, registration samples and
every metric's ground-truth side are shared by all its reconstructions); a registration is computed once
per reconstruction and reused by every metric (stored transforms are applied, not recomputed).
"""

from __future__ import annotations

import io
import time

import numpy as np
import trimesh
from prefect import task

from schemas.rows import RegistrationRow, ScoreRow
from scout.catalog.mesh_io import load_object_mesh
from scout.errors import ScoutError
from scout.metrics.contract import ScoringPair
from scout.metrics.registry import get_metric
from scout.register import Registration, RegistrationConfig, prepare_target, register_meshes, registered_recon
from tasks.artifacts import read_bytes


def _load_recon(uri: str) -> trimesh.Trimesh:
    return trimesh.load(io.BytesIO(read_bytes(uri)), file_type="ply", process=False, force="mesh")


def _failure_rows(cell: dict, reason: str) -> list[dict]:
    return [ScoreRow(recon_id=cell["recon_id"], metric=m["metric"], metric_version=m["metric_version"],
                     value=float(get_metric(m["metric"]).worst_value), failed=True, seconds=0.0,
                     registration_version=None).to_row() for m in cell["metrics"]]


def _stored(row: dict) -> Registration:
    return Registration(transform=np.asarray(row["transform"], float).reshape(4, 4), method=row["method"],
                        version=row["method_version"], params=row["params"], chamfer_before=row["chamfer_before"],
                        chamfer_after=row["chamfer_after"], seconds=0.0)


def score_cells_of_object(obj: dict, cells: list[dict], seed: int = 0) -> dict[str, list]:
    """``cells``: recon_id, status, mesh_uri, ``registration`` (stored row or None), ``metrics`` to compute;
    ``errors`` lists the (recon_id, metric) cells whose metric raised (not stored: the next run retries them)."""
    config = RegistrationConfig()
    # Geometry only: the texture does not change the mesh's vertices or faces, and decoding it costs time.
    gt = load_object_mesh(obj["mesh_uri"], None, obj.get("units") or "m")
    out: dict[str, list] = {"registrations": [], "scores": [], "errors": []}
    try:
        target = prepare_target(gt, config, seed)
    except (ScoutError, ValueError) as exc:  # an unusable ground truth: every cell scores as a failure
        out["scores"] = [row for cell in cells for row in _failure_rows(cell, str(exc))]
        return out
    base: ScoringPair | None = None  # shares the ground truth's samples, trees and renders across reconstructions
    for cell in cells:
        if cell["status"] != "ok" or not cell["mesh_uri"]:
            out["scores"] += _failure_rows(cell, cell["status"])
            continue
        try:
            recon = _load_recon(cell["mesh_uri"])
            if cell.get("registration") is None:
                reg = register_meshes(recon, gt, config, seed=seed, target=target)
                out["registrations"].append(RegistrationRow(
                    recon_id=cell["recon_id"], method=reg.method, method_version=reg.version,
                    transform=np.asarray(reg.transform).ravel().tolist(), params=reg.params,
                    chamfer_before=reg.chamfer_before, chamfer_after=reg.chamfer_after,
                    seconds=reg.seconds).to_row())
            else:
                reg = _stored(cell["registration"])
            recon_n = registered_recon(recon, reg)
            pair = (base.with_recon(recon_n) if base is not None
                    else ScoringPair(recon_n, target.mesh, seed=seed, metres_per_unit=target.radius))
            base = base or pair
        except (ScoutError, ValueError) as exc:  # an unusable mesh scores as a failure, with the reason kept
            out["scores"] += _failure_rows(cell, str(exc))
            continue
        for m in cell["metrics"]:
            metric = get_metric(m["metric"])
            start = time.perf_counter()
            try:
                value = metric.score(pair)
            except Exception as exc:  # the metric's own fault, not the model's: this cell stays missing, the rest lands
                out["errors"].append(f"{cell['recon_id']} {metric.name}: {type(exc).__name__}: {exc}")
                continue
            out["scores"].append(ScoreRow(
                recon_id=cell["recon_id"], metric=metric.name, metric_version=metric.version, value=float(value),
                failed=False, seconds=time.perf_counter() - start, registration_version=reg.version).to_row())
    return out


score_object_cells = task(name="score-object")(score_cells_of_object)
