"""`model_costs` shows measured beside declared costs and says which one routers use; warehouse.costs reads that."""

from __future__ import annotations

import pytest

from warehouse import Warehouse
from warehouse.costs import model_costs

MODELS = [  # (model, kind, declared costs, [(wall_s, peak_mem_mb, peak_gpu_mem_mb), ...])
    ("cpu-model", "viewpoint_dependent", {"latency_s": 0.1, "gpu_memory_gb": 0.0}, [(0.2, 512.0, None), (0.4, 1024.0, None)]),
    ("gpu-model", "viewpoint_dependent", {"latency_s": 0.5, "gpu_memory_gb": 6.0}, [(2.0, 3072.0, 4096.0)]),
    ("gpu-unmeasured", "viewpoint_dependent", {"latency_s": 10.0, "gpu_memory_gb": 24.0}, [(30.0, 2048.0, None)]),
    ("never-run", "viewpoint_dependent", {"latency_s": 30.0, "gpu_memory_gb": 16.0}, []),
    ("scanner", "view_invariant", {"capture_s": 72.0, "gpu_memory_gb": 0.0}, [(1.0, 256.0, 0.0)]),
]


@pytest.fixture
def wh(data_dir) -> Warehouse:
    warehouse = Warehouse(data_dir)
    warehouse.insert("models", [{"model": m, "model_version": "1", "kind": k, "declared_costs": d}
                                for m, k, d, _ in MODELS])
    warehouse.insert("reconstructions", [
        {"recon_id": f"{m}-{i}", "object_id": "o", "model": m, "model_version": "1", "status": "ok", "wall_s": w,
         "peak_mem_mb": mem, "peak_gpu_mem_mb": gpu} for m, _, _, runs in MODELS for i, (w, mem, gpu) in enumerate(runs)])
    return warehouse


def test_the_view_says_which_cost_routers_use(wh):
    rows = {r["model"]: r for r in wh.query("SELECT * FROM model_costs").to_pylist()}
    expect = {"cpu-model": (0.3, "measured", 0.75, "measured RAM"),
              "gpu-model": (2.0, "measured", 4.0, "measured GPU"),
              "gpu-unmeasured": (30.0, "measured", 24.0, "declared GPU"),
              "never-run": (30.0, "declared", 16.0, "declared GPU"),
              "scanner": (73.0, "measured + declared capture", 0.25, "measured RAM")}
    for model, (latency, latency_from, memory, memory_from) in expect.items():
        row = rows[model]
        assert (row["latency_s"], row["latency_from"], row["memory_gb"], row["memory_from"]) == \
            pytest.approx((latency, latency_from, memory, memory_from)), model
    assert rows["cpu-model"]["median_peak_gpu_mem_mb"] is None  # no GPU visible: NULL, never 0
    assert rows["gpu-model"]["declared_gpu_memory_gb"] == 6.0 and rows["gpu-model"]["median_peak_gpu_mem_mb"] == 4096.0
    costs = model_costs(wh, [m for m, *_ in MODELS])
    for model, (latency, _, memory, _) in expect.items():
        assert (costs[model]["latency_s"], costs[model]["memory_gb"]) == pytest.approx((latency, memory)), model
    assert costs["gpu-model"]["gpu_memory_gb"] == 6.0  # the declared costs stay beside them
