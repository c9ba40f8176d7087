"""Flow `train`: fit one router on a dataset's whole score matrix (a task), record the run."""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from scout.ids import stable_hash
from scout.routing.runtime.artifact import data_fingerprint
from tasks.train import train_router_task
from warehouse import Warehouse
from warehouse.costs import model_costs
from warehouse.lookups import router_run_exists
from warehouse.matrix import load_training_data, resolve_extractor


@flow(name="train", log_prints=True)
def train_flow(data_dir: str, metric: str, router: str = "scout", dataset: str | None = None,
               extractor: str = "handcrafted", out: str | None = None, seed: int = 0,
               profile: str | None = None) -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    ext_name, ext_version = resolve_extractor(wh, extractor, dataset)
    data = load_training_data(wh, metric, ext_name, ext_version, dataset)
    fingerprint = data_fingerprint(data.X, data.S, data.objects.astype(str))
    run_id = "run_" + stable_hash("train", router, metric, dataset, ext_name, ext_version, fingerprint, seed)
    target = Path(out) if out else wh.artifacts_dir / "routers" / run_id
    if router_run_exists(wh, run_id) and (target / "router.json").is_file():
        return {"stage": "train", "computed": 0, "skipped": 1, "failed": 0, "run_id": run_id, "inputs": data.inputs,
                "artifact": str(target), "seconds": round(time.perf_counter() - start, 2)}
    row = train_router_task.submit(data, router, metric, run_id, dataset, fingerprint, model_costs(wh, data.models),
                                   str(target.resolve()), seed, profile).result()
    wh.insert("router_runs", [row], on_conflict="update")
    return {"stage": "train", "computed": 1, "failed": 0, "run_id": run_id, "artifact": str(target),
            "inputs": data.inputs, "seconds": round(time.perf_counter() - start, 2)}
