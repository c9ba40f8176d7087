"""Flow `generate`: plan the missing views (ANTI JOIN), render them per object on Dask, insert the rows."""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from flows.collect import collect_rows

from scout.ids import view_id
from scout.render.camera import protocol_views
from tasks.render import render_object_views
from warehouse import Warehouse
from warehouse.plan import missing_views, valid_objects

RENDERABLE_SOURCES_SQL = "SELECT dataset FROM datasets WHERE source NOT IN ('npz', 'bigbird')"


def renderer_config(width: int, height: int, fov_y_deg: float) -> str:
    from scout.render.backend import renderer_config as config  # defined by the render backend
    return config(width, height, fov_y_deg)


def plan_generate(wh: Warehouse, dataset: str | None, protocols: list[str], lightings: list[str],
                  width: int, height: int, fov_y_deg: float = 40.0, limit: int | None = None
                  ) -> list[tuple[dict, list[dict]]]:
    """(object, missing view cells) for every object that still lacks a requested view."""
    config = renderer_config(width, height, fov_y_deg)
    renderable = {r[0] for r in wh.rows(RENDERABLE_SOURCES_SQL)}
    objects = [o for o in valid_objects(wh, dataset) if o["dataset"] in renderable]
    if limit is not None:
        objects = objects[:limit]
    expected = [
        {"view_id": view_id(o["object_id"], p, e, a, light, config), "object_id": o["object_id"], "protocol": p,
         "elevation": e, "azimuth": a, "lighting": light, "renderer": config}
        for o in objects for p in protocols for (e, a) in protocol_views(p) for light in lightings
    ]
    missing = missing_views(wh, expected)
    by_object: dict[str, list[dict]] = {}
    for cell in missing:
        by_object.setdefault(cell["object_id"], []).append(cell)
    return [(o, by_object[o["object_id"]]) for o in objects if o["object_id"] in by_object]


@flow(name="generate", log_prints=True)
def generate_flow(data_dir: str, protocols: list[str], lightings: list[str], dataset: str | None = None,
                  width: int = 256, height: int = 256, fov_y_deg: float = 40.0, limit: int | None = None) -> dict:
    """Render every missing (object, protocol view, lighting) cell and insert the view rows in one transaction."""
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    plan = plan_generate(wh, dataset, protocols, lightings, width, height, fov_y_deg, limit)
    futures = [render_object_views.submit(obj, cells, str(wh.artifacts_dir), width, height, fov_y_deg)
               for obj, cells in plan]
    rows, failures = collect_rows(futures, [obj["name"] for obj, _ in plan])
    inserted = wh.insert("views", rows)
    return {"stage": "generate", "computed": inserted, "skipped": 0, "failed": len(failures),
            "failures": failures, "objects": len(plan), "seconds": round(time.perf_counter() - start, 2)}
