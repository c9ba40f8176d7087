"""Flow `features`: compute each view's image features once per extractor version."""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from flows.collect import collect
from scout.features.registry import get_extractor
from tasks.features import extract_view_features
from warehouse import Warehouse
from warehouse.plan import plan_missing_features

BATCH = 64


def plan_features(wh: Warehouse, extractor: str, dataset: str | None = None) -> list[dict]:
    ext = get_extractor(extractor)
    return plan_missing_features(wh, ext.name, ext.version, dataset)


@flow(name="features", log_prints=True)
def features_flow(data_dir: str, extractor: str = "handcrafted", dataset: str | None = None) -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    views = plan_features(wh, extractor, dataset)
    chunks = [views[i:i + BATCH] for i in range(0, len(views), BATCH)]
    futures = [extract_view_features.submit(chunk, extractor) for chunk in chunks]
    labels = [f"views {i * BATCH}-{i * BATCH + len(c) - 1}" for i, c in enumerate(chunks)]
    done = collect(futures, labels, lambda rows: wh.insert("features", rows), "features", [len(c) for c in chunks],
                   "views")
    return {"stage": "features", "computed": done.stored, "failed": done.failed_units, "failures": done.failures,
            "seconds": round(time.perf_counter() - start, 2)}
