"""Flow `generate`: plan the missing views (ANTI JOIN), render them per object on Dask, insert the rows."""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from flows.collect import collect
from scout.ids import view_id
from scout.render.camera import protocol_views
from tasks.ingest import capture_cells, ingest_object_views
from tasks.render import render_object_views
from warehouse import Warehouse
from warehouse.lookups import bigbird_objects, renderable_objects
from warehouse.plan import plan_missing_views


def renderer_config(width: int, height: int, fov_y_deg: float) -> str:
    from scout.render.backend import renderer_config as config  # defined by the render backend
    return config(width, height, fov_y_deg)


def plan_generate(wh: Warehouse, dataset: str | None, protocols: list[str], lightings: list[str],
                  width: int, height: int, fov_y_deg: float = 40.0, limit: int | None = None
                  ) -> list[tuple[dict, list[dict]]]:
    """(object, missing view cells) for every object that still lacks a requested view."""
    config = renderer_config(width, height, fov_y_deg)
    objects = renderable_objects(wh, dataset, limit)
    expected = [
        {"view_id": view_id(o["object_id"], p, e, a, light, config), "object_id": o["object_id"], "protocol": p,
         "elevation": e, "azimuth": a, "lighting": light, "renderer": config}
        for o in objects for p in protocols for (e, a) in protocol_views(p) for light in lightings
    ]
    missing = plan_missing_views(wh, expected)
    by_object: dict[str, list[dict]] = {}
    for cell in missing:
        by_object.setdefault(cell["object_id"], []).append(cell)
    return [(o, by_object[o["object_id"]]) for o in objects if o["object_id"] in by_object]


def plan_ingest(wh: Warehouse, dataset: str | None = None, limit: int | None = None
                ) -> list[tuple[dict, str, dict[str, str]]]:
    """(object, dataset root, {capture config: view_id}) for real BigBIRD captures not yet stored as views."""
    from scout.catalog.mesh_io import uri_to_path

    plan = []
    for obj in bigbird_objects(wh, dataset, limit):
        root = str(uri_to_path(obj.pop("root_uri")))
        missing = plan_missing_views(wh, capture_cells(obj, root))
        if missing:
            plan.append((obj, root, {m["config"]: m["view_id"] for m in missing}))
    return plan


@flow(name="generate", log_prints=True)
def generate_flow(data_dir: str, protocols: list[str], lightings: list[str], dataset: str | None = None,
                  width: int = 256, height: int = 256, fov_y_deg: float = 40.0, limit: int | None = None) -> dict:
    """Render every missing (object, protocol view, lighting) cell and ingest missing real (BigBIRD) captures;
    each object's view rows are inserted (in one transaction) as soon as its task finishes."""
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    plan = plan_generate(wh, dataset, protocols, lightings, width, height, fov_y_deg, limit)
    futures = [render_object_views.submit(obj, cells, str(wh.artifacts_dir), width, height, fov_y_deg)
               for obj, cells in plan]
    real = plan_ingest(wh, dataset, limit)
    futures += [ingest_object_views.submit(obj, root, ids, str(wh.artifacts_dir)) for obj, root, ids in real]
    labels = [obj["name"] for obj, _ in plan] + [obj["name"] for obj, _, _ in real]
    units = [len(cells) for _, cells in plan] + [len(ids) for _, _, ids in real]
    done = collect(futures, labels, lambda rows: wh.insert("views", rows), "generate", units, "views")
    return {"stage": "generate", "computed": done.stored, "skipped": 0, "failed": done.failed_units,
            "failures": done.failures, "objects": len(plan) + len(real),
            "seconds": round(time.perf_counter() - start, 2)}
