"""The appendix analyses' tables (migration 0008): which seeds a run lacks, and a run's rows read back in the shape
the per-seed functions return them (scout/routing/evaluation/experiments/), so their summaries apply unchanged."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import pyarrow as pa

from warehouse.connect import Warehouse

# analysis -> its table; the SQL below names only these constants
TABLES = {"proxy_ablation": "experiment_proxy_ablation", "scalability": "experiment_scalability",
          "sweep": "experiment_sweeps", "policy": "experiment_policy"}
_ORDER = {"proxy_ablation": "seed, z_mode, subspace", "scalability": "seed, router, n_invariant, subspace",
          "sweep": "seed, value_index", "policy": "seed, router, subspace, grouping, group_label, model"}


def _table(analysis: str) -> str:
    if analysis not in TABLES:
        raise ValueError(f"unknown analysis {analysis!r}; known: {sorted(TABLES)}")
    return TABLES[analysis]


def plan_missing_seeds(wh: Warehouse, run_id: str, analysis: str, seeds: Sequence[int]) -> list[int]:
    """The seeds of ``seeds`` without rows in run ``run_id`` (a seed's rows land together), in the given order."""
    wanted = pa.table({"i": pa.array(range(len(seeds)), pa.int64()), "seed": pa.array(list(seeds), pa.int64())})
    with wh.connect(read_only=True) as con:
        con.register("wanted", wanted)
        rows = con.execute(f"SELECT w.seed FROM wanted w ANTI JOIN (SELECT DISTINCT seed FROM {_table(analysis)}"
                           " WHERE run_id = ?) s ON s.seed = w.seed ORDER BY w.i", [run_id]).fetchall()
    return [r[0] for r in rows]


def as_analysis_row(analysis: str, metric: str, row: dict[str, Any]) -> dict[str, Any]:
    """A stored row as its per-seed function returned it (``group``, ``rows``, the sweep's value decoded)."""
    out = {k: v for k, v in row.items() if k != "run_id"}
    if analysis == "policy":
        out["group"], out["rows"] = out.pop("group_label"), out.pop("n_rows")
    if analysis == "sweep":
        out["value"] = json.loads(out["value"]) if isinstance(out["value"], str) else out["value"]
    return {"analysis": analysis, "metric": metric, **out}


def experiment_rows(wh_or_con: Any, run_id: str, analysis: str, metric: str,
                    seeds: Sequence[int] | None = None) -> list[dict[str, Any]]:
    """Run ``run_id``'s rows (of ``seeds`` only, when given) as the per-seed functions return them, by seed.

    ``wh_or_con``: a Warehouse or an open DuckDB connection (the report's)."""
    sql = (f"SELECT * FROM {_table(analysis)} WHERE run_id = ? AND (? IS NULL OR list_contains(?, seed))"
           f" ORDER BY {_ORDER[analysis]}")
    wanted = None if seeds is None else [int(s) for s in seeds]
    params = [run_id, wanted, wanted]
    table = (wh_or_con.query(sql, params) if isinstance(wh_or_con, Warehouse)
             else wh_or_con.sql(sql, params=params).to_arrow_table())
    return [as_analysis_row(analysis, metric, r) for r in table.to_pylist()]


def experiment_run_rows(wh: Warehouse, run_ids: Sequence[str]) -> list[dict[str, Any]]:
    """The experiment_runs rows of ``run_ids`` (params decoded), in the given order."""
    found = {r["run_id"]: r for r in wh.query(
        "SELECT run_id, analysis, dataset, metric, params, created_at::VARCHAR AS created_at FROM experiment_runs"
        " WHERE list_contains(?, run_id)", [list(run_ids)]).to_pylist()}
    return [{**found[r], "params": json.loads(found[r]["params"] or "{}")} for r in run_ids if r in found]
