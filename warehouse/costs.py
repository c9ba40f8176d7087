"""Per-model named costs for cost vectors: measured medians (wall time, peak memory) beside declared ones."""

from __future__ import annotations

import json

from warehouse.connect import Warehouse


def model_costs(wh: Warehouse, models: list[str]) -> dict[str, dict[str, float]]:
    """``{model: {latency_s, memory_gb, <declared>...}}``; latency of a view-invariant model includes its
    declared capture time, since the robot waits for the capture too."""
    out: dict[str, dict[str, float]] = {}
    for model, kind, declared, wall, mem in wh.rows(
            "SELECT model, kind, declared_costs, median_wall_s, median_peak_mem_mb FROM model_costs"):
        if model not in models:
            continue
        costs = {k: float(v) for k, v in (json.loads(declared) if declared else {}).items()}
        measured = float(wall) if wall is not None else costs.get("latency_s", 0.0)
        costs["latency_s"] = measured + costs.get("capture_s", 0.0)
        costs["memory_gb"] = float(mem) / 1024.0 if mem is not None else costs.get("gpu_memory_gb", 0.0)
        out[model] = costs
    for model in models:
        out.setdefault(model, {})
    return out


def family_costs(costs: dict[str, dict[str, float]], models: list[str], kinds: list[str]) -> dict[str, list[float]]:
    """The three deferral families' cost vectors for this pool, in the protocol's column order
    (latency: dependent then view-invariant columns; memory and latency x memory: dependent only)."""
    dep = [m for m, k in zip(models, kinds) if k == "viewpoint_dependent"]
    inv = [m for m, k in zip(models, kinds) if k != "viewpoint_dependent"]
    if any("latency_s" not in costs[m] for m in models):
        return {}
    return {"latency": [costs[m]["latency_s"] for m in dep + inv],
            "memory": [costs[m]["memory_gb"] for m in dep],
            "latency_memory": [costs[m]["latency_s"] * costs[m]["memory_gb"] for m in dep]}
