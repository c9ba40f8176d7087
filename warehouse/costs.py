"""Per-model named costs for cost vectors: measured medians (wall time, peak memory) beside declared ones."""

from __future__ import annotations

import json

from warehouse.connect import Warehouse


def model_costs(wh: Warehouse, models: list[str]) -> dict[str, dict[str, float]]:
    """``{model: {latency_s, memory_gb, <declared>...}}``: the declared costs with latency_s and memory_gb as the
    model_costs view chooses them (measured where measured; its columns latency_from and memory_from say which)."""
    out: dict[str, dict[str, float]] = {}
    for model, declared, latency, memory in wh.rows(
            "SELECT model, declared_costs, latency_s, memory_gb FROM model_costs"):
        if model not in models:
            continue
        costs = {k: float(v) for k, v in (json.loads(declared) if declared else {}).items()}
        costs["latency_s"], costs["memory_gb"] = float(latency), float(memory)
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
