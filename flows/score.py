"""Flow `score`: plan the missing (reconstruction, metric) cells, register what is not registered,
score on Dask in balanced per-object chunks, insert each chunk's registrations and scores in one transaction,
refresh the wide views."""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from prefect import flow

from flows.collect import collect
from schemas.rows import MetricRow
from scout.metrics.registry import get_metric, list_metrics
from scout.register import RegistrationConfig
from tasks.score import same_mesh_groups, score_object_cells
from warehouse import Warehouse
from warehouse.lookups import valid_objects
from warehouse.plan import plan_missing_scores
from warehouse.views import refresh_wide_views


# Distinct meshes per task: the ground truth's side (~0.26 s per task: its samples, trees, 24 renders and
# occupancy) is then ~2% of a task's work, and an object's 15-60 meshes still split into tasks to balance.
CHUNK = 12


def balanced_tasks(plan: dict[str, list[dict]], chunk: int = CHUNK) -> list[tuple[str, list[dict]]]:
    """(object_id, cells) tasks: each object's distinct meshes in near-equal chunks of at most ``chunk``, the cells
    sharing a mesh in one task (they are scored once and stored together), largest first, so the last tasks to
    finish are short ones and the workers end together (longest-processing-time order)."""
    tasks = []
    for oid, cells in plan.items():
        groups = list(same_mesh_groups(cells))
        parts = np.array_split(np.arange(len(groups)), -(-len(groups) // chunk))  # near-equal, larger first
        tasks += [(oid, len(part), [cell for i in part for cell in groups[i]]) for part in parts]
    return [(oid, cells) for oid, _, cells in sorted(tasks, key=lambda task: -task[1])]  # stable: ties keep order


def select_metrics(names: list[str] | None):
    if not names:
        return list_metrics()
    return [get_metric(n) for n in names]


def metric_rows(metrics) -> list[dict]:
    return [MetricRow(metric=m.name, metric_version=m.version, direction=m.direction,
                      worst_value=float(m.worst_value), params=m.params).to_row() for m in metrics]


def plan_score(wh: Warehouse, metrics, dataset: str | None = None) -> dict[str, list[dict]]:
    """object_id -> cells (one per reconstruction of a current model version missing any metric)."""
    missing = plan_missing_scores(wh, [(m.name, m.version) for m in metrics], RegistrationConfig().version, dataset)
    cells: dict[str, dict] = {}
    for row in missing:
        cell = cells.setdefault(row["recon_id"], {k: row[k] for k in (
            "recon_id", "object_id", "status", "mesh_uri", "mesh_sha256", "registration")} | {"metrics": []})
        cell["metrics"].append({"metric": row["metric"], "metric_version": row["metric_version"]})
    by_object: dict[str, list[dict]] = defaultdict(list)
    for cell in cells.values():
        by_object[cell["object_id"]].append(cell)
    return dict(by_object)


@flow(name="score", log_prints=True)
def score_flow(data_dir: str, metrics: list[str] | None = None, dataset: str | None = None, seed: int = 0) -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    chosen = select_metrics(metrics)
    wh.insert("metrics", metric_rows(chosen))
    plan = plan_score(wh, chosen, dataset)
    objects = {o["object_id"]: o for o in valid_objects(wh, dataset)}
    tasks = balanced_tasks(plan)
    futures = [score_object_cells.submit(objects[oid], cells, seed) for oid, cells in tasks]
    totals = {"registrations": 0, "failed": 0}
    metric_errors: list[str] = []

    def store(result: dict) -> int:  # an object's registrations and scores land together or not at all
        counts = wh.insert_many({"registrations": result["registrations"], "scores": result["scores"]})
        totals["registrations"] += counts.get("registrations", 0)
        totals["failed"] += sum(r["failed"] for r in result["scores"]) + len(result["errors"])
        metric_errors.extend(result["errors"])
        return counts.get("scores", 0)

    done = collect(futures, [objects[oid]["name"] for oid, _ in tasks], store, "score",
                   [len(cells) for _, cells in tasks], "reconstructions")
    lost = sum(len(cell["metrics"]) for i in done.failed_index for cell in tasks[i][1])  # cells of failed tasks
    refresh_wide_views(wh, [m.name for m in chosen])
    meshes = sum(len(list(same_mesh_groups(cells))) for _, cells in tasks)  # what was registered and scored
    return {"stage": "score", "computed": done.stored, "registered": totals["registrations"],
            "reconstructions": sum(len(cells) for _, cells in tasks), "distinct_meshes": meshes,
            "failed": totals["failed"] + lost, "failures": sorted(done.failures + metric_errors),
            "seconds": round(time.perf_counter() - start, 2)}
