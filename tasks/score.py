"""Register and score every missing (reconstruction, metric) cell of one object; return the rows.

The ground truth loads and is prepared once per object (its normalization, registration samples and
every metric's ground-truth side are shared by all its reconstructions); a registration is computed once
per distinct mesh and reused by every metric (stored transforms are applied, not recomputed).
Reconstructions with byte-identical meshes (the same ``mesh_sha256``: a model that ignores the lighting
gives one mesh for a view's flash and surround renders) are registered and scored once: registration and
scores are functions of (ground truth, mesh bytes, versions, seed) alone, since every sample seed hashes the
mesh's content and never its recon_id. Each of them still gets its own rows.
"""

from __future__ import annotations

import io
import time
from collections.abc import Iterator

import numpy as np
import trimesh

from schemas.rows import RegistrationRow, ScoreRow
from scout.catalog.mesh_io import load_object_mesh
from scout.errors import ScoutError
from scout.metrics.contract import ScoringPair
from scout.metrics.registry import get_metric
from scout.register import (Registration, RegistrationConfig, RegistrationTarget, prepare_target, register_meshes,
                            registered_recon)
from tasks.artifacts import read_bytes
from tasks.memory import worker_task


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


def _registration_row(recon_id: str, reg: Registration) -> dict:
    return RegistrationRow(recon_id=recon_id, method=reg.method, method_version=reg.version,
                           transform=np.asarray(reg.transform).ravel().tolist(), params=reg.params,
                           chamfer_before=reg.chamfer_before, chamfer_after=reg.chamfer_after,
                           seconds=reg.seconds).to_row()


def same_mesh_groups(cells: list[dict]) -> Iterator[list[dict]]:
    """The cells in groups that share one mesh (by mesh_sha256), in first-seen order; a cell without a hash
    or without a usable mesh is a group of its own."""
    groups: dict[str, list[dict]] = {}
    for cell in cells:
        usable = cell.get("status") == "ok" and cell.get("mesh_uri") and cell.get("mesh_sha256")
        groups.setdefault(f"sha:{cell['mesh_sha256']}" if usable else f"recon:{cell['recon_id']}", []).append(cell)
    return iter(groups.values())


def _score_group(group: list[dict], gt: trimesh.Trimesh, target: RegistrationTarget, config: RegistrationConfig,
                 seed: int, base: ScoringPair | None, out: dict[str, list]) -> ScoringPair | None:
    """Rows of one group of reconstructions sharing a mesh: one registration, each metric computed once."""
    first = group[0]
    if first["status"] != "ok" or not first["mesh_uri"]:
        out["scores"] += _failure_rows(first, first["status"])
        return base
    try:
        recon = _load_recon(first["mesh_uri"])
        stored = next((c["registration"] for c in group if c.get("registration") is not None), None)
        reg = _stored(stored) if stored is not None else register_meshes(recon, gt, config, seed=seed, target=target)
        for cell in group:
            if cell.get("registration") is None:
                out["registrations"].append(_registration_row(cell["recon_id"], reg))
        recon_n = registered_recon(recon, reg)
        pair = (base.with_recon(recon_n) if base is not None
                else ScoringPair(recon_n, target.mesh, seed=seed, metres_per_unit=target.radius))
    except (ScoutError, ValueError) as exc:  # an unusable mesh scores as a failure, with the reason kept
        for cell in group:
            out["scores"] += _failure_rows(cell, str(exc))
        return base
    computed: dict[tuple[str, str], tuple[float, float]] = {}  # (metric, version) -> (value, seconds)
    raised: dict[tuple[str, str], str] = {}  # the metric's own fault, not the model's: its cells stay missing
    for cell in group:
        for m in cell["metrics"]:
            metric = get_metric(m["metric"])
            key = (metric.name, metric.version)
            if key not in computed and key not in raised:
                start = time.perf_counter()
                try:
                    computed[key] = (float(metric.score(pair)), time.perf_counter() - start)
                except Exception as exc:
                    raised[key] = f"{type(exc).__name__}: {exc}"
            if key in raised:
                out["errors"].append(f"{cell['recon_id']} {metric.name}: {raised[key]}")
                continue
            value, seconds = computed[key]
            out["scores"].append(ScoreRow(
                recon_id=cell["recon_id"], metric=metric.name, metric_version=metric.version, value=value,
                failed=False, seconds=seconds, registration_version=reg.version).to_row())
    return base or pair


def score_cells_of_object(obj: dict, cells: list[dict], seed: int = 0) -> dict[str, list]:
    """``cells``: recon_id, status, mesh_uri, mesh_sha256 (optional), ``registration`` (stored row or None),
    ``metrics`` to compute; ``errors`` lists the (recon_id, metric) cells whose metric raised (not stored: the next
    run retries them)."""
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
    for group in same_mesh_groups(cells):
        base = _score_group(group, gt, target, config, seed, base, out)
    return out


score_object_cells = worker_task("score-object")(score_cells_of_object)
