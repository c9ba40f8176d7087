"""Flow `reconstruct`: plan the missing (view, model) and (object, view-invariant model) cells of the pool, run
them per object on Dask (on workers that offer the resources a model declares, such as GPU=1), insert the rows
of each finished batch."""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from contextlib import nullcontext
from pathlib import Path

import dask
from prefect import flow

from flows.collect import drain
from flows.pool import model_rows, select_models, source_json
from scout.errors import InvalidInputError
from scout.ids import recon_id
from scout.reconstruct.contract import ModelKind, ModelSpec
from tasks.reconstruct import close_model_processes, reconstruct_object_cells
from warehouse import Warehouse
from warehouse.lookups import object_views, valid_objects
from warehouse.plan import plan_missing_reconstructions

MISSING_RESOURCES = ("skip", "stop")
log = logging.getLogger("scout.progress")


class MissingResourceWorkersError(InvalidInputError):
    """Planned cells need a Dask resource that no connected worker offers (and the run was told to stop)."""


def plan_reconstruct(wh: Warehouse, specs: list[ModelSpec], dataset: str | None = None,
                     retry_failed: bool = False) -> list[dict]:
    """Every expected cell without a stored row (or with a failed one, when retrying); each carries its model's
    source and resources, so a worker needs neither registry nor warehouse to run it."""
    views_of = object_views(wh, dataset)
    sources = {spec.name: source_json(spec) for spec in specs}
    expected = []
    for obj in valid_objects(wh, dataset):
        object_id = obj["object_id"]
        if object_id not in views_of:
            continue
        for spec in specs:
            if spec.kind == ModelKind.VIEW_INVARIANT:
                inputs = [(object_id, None)]
            else:
                inputs = [(v["view_id"], v) for v in views_of[object_id]]
            expected += [{"recon_id": recon_id(input_id, spec.name, spec.version), "object_id": object_id,
                          "model": spec.name, "model_version": spec.version, "timeout_s": spec.timeout_s,
                          "view": view, "inputs": list(spec.inputs), "resources": spec.resources,
                          "source": sources[spec.name]}
                         for input_id, view in inputs]
    return plan_missing_reconstructions(wh, expected, retry_failed)


def batches(cells: list[dict]) -> list[tuple[str, dict, list[dict]]]:
    """One batch per (object, resource set): CPU models of an object share one task."""
    grouped: dict[tuple, list[dict]] = defaultdict(list)
    for cell in cells:
        grouped[(cell["object_id"], tuple(sorted(cell["resources"].items())))].append(cell)
    return [(oid, dict(res), group) for (oid, res), group in grouped.items()]


def dask_client():
    """This flow's Dask client, or None when the flow runs without Dask."""
    from prefect.context import get_run_context

    client = getattr(getattr(get_run_context(), "task_runner", None), "client", None)
    return client if client is not None and hasattr(client, "scheduler_info") else None


def connected_worker_resources() -> list[dict[str, float]] | None:
    """The resources each worker of this flow's Dask cluster offers, or None when the flow runs without Dask."""
    client = dask_client()
    if client is None:
        return None
    return [dict(info.get("resources") or {}) for info in client.scheduler_info(n_workers=-1)["workers"].values()]


def release_model_processes() -> int:
    """Close the idle model processes on every worker (or in this process without Dask) once the stage is done:
    each keeps its models' memory (~0.9 GB after a pool run) through the stages that follow. Returns the count."""
    client = dask_client()
    if client is None:
        return close_model_processes()
    return sum(client.run(close_model_processes).values())


def unplaceable(cells: list[dict], offered: list[dict[str, float]]) -> dict[tuple, list[str]]:
    """(resource, amount) pairs no worker offers -> the models whose cells need them."""
    missing: dict[tuple, set[str]] = defaultdict(set)
    for cell in cells:
        needs = cell["resources"]
        if needs and not any(all(w.get(k, 0) >= v for k, v in needs.items()) for w in offered):
            missing[tuple(sorted(needs.items()))].add(cell["model"])
    return {need: sorted(models) for need, models in missing.items()}


def placement_message(missing: dict[tuple, list[str]]) -> str:
    parts = [f"models {models} need {', '.join(f'{k}={v:g}' for k, v in need)}" for need, models in missing.items()]
    flags = " ".join(f"--resources {','.join(f'{k}={v:g}' for k, v in need)}" for need in missing)
    return (f"no connected Dask worker offers what {'; '.join(parts)}; start such a worker (`dask worker "
            f"tcp://SCHEDULER:8786 {flags}`) and pass --dask-address tcp://SCHEDULER:8786")


def place_cells(cells: list[dict], on_missing: str) -> tuple[list[dict], int]:
    """(the cells some connected worker can run, how many were skipped); ``on_missing="stop"`` raises instead of
    skipping, so a stage never waits for a worker that does not exist."""
    if on_missing not in MISSING_RESOURCES:
        raise InvalidInputError(f"--missing-resources must be one of {MISSING_RESOURCES}, got {on_missing!r}")
    offered = connected_worker_resources()
    if offered is None or not any(c["resources"] for c in cells):
        return cells, 0
    missing = unplaceable(cells, offered)
    if not missing:
        return cells, 0
    message = placement_message(missing)
    if on_missing == "stop":
        raise MissingResourceWorkersError(message)
    blocked = {tuple(sorted(c["resources"].items())) for c in cells} & set(missing)
    kept = [c for c in cells if tuple(sorted(c["resources"].items())) not in blocked]
    log.warning(f"reconstruct: skipping {len(cells) - len(kept)} cells: {message}")
    return kept, len(cells) - len(kept)


@flow(name="reconstruct", log_prints=True)
def reconstruct_flow(data_dir: str, models: list[str] | None = None, dataset: str | None = None,
                     retry_failed: bool = False, seed: int = 0, missing_resources: str = "skip") -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    specs = select_models(models, wh)
    wh.insert("models", model_rows(specs))
    cells, skipped = place_cells(plan_reconstruct(wh, specs, dataset, retry_failed), missing_resources)
    objects = {o["object_id"]: o for o in valid_objects(wh, dataset)}
    futures, labels, units = [], [], []
    for object_id, resources, group in sorted(batches(cells), key=lambda b: -len(b[2])):  # longest first
        with dask.annotate(resources=resources) if resources else nullcontext():
            futures.append(reconstruct_object_cells.submit(objects[object_id], group, str(wh.artifacts_dir), seed))
        labels.append(f"{objects[object_id]['name']} ({len(group)} cells)")
        units.append(len(group))
    failed_rows = returned = 0

    def store(rows: list[dict]) -> int:
        nonlocal failed_rows, returned
        failed_rows += sum(r["status"] != "ok" for r in rows)
        returned += len(rows)
        return wh.insert("reconstructions", rows, on_conflict="update" if retry_failed else "nothing")

    changed, failures = drain(futures, labels, store, "reconstruct", units)
    released = release_model_processes()
    failed = failed_rows + len(cells) - returned  # failed rows, and the cells of batches that raised
    return {"stage": "reconstruct", "computed": changed, "failed": failed, "failures": failures,
            "cells_failed": failed_rows, "skipped": skipped, "model_processes_closed": released,
            "seconds": round(time.perf_counter() - start, 2)}
