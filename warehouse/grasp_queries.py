"""The grasp experiments' reads (issue 18): what is missing (ANTI JOINs), the reconstructions of the chosen views
with their stored registrations, and the Table 5 / Table 7 cells, on one read connection each."""

from __future__ import annotations

import json

import duckdb
import pyarrow as pa

from warehouse.connect import Warehouse


def _absent(wh: Warehouse, keys: pa.Table, stored_sql: str, params: list) -> list[tuple]:
    """The rows of ``keys`` (registered as ``wanted``) that ``stored_sql`` (an ANTI JOIN on it) leaves."""
    with wh.connect(read_only=True) as con:
        con.register("wanted", keys)
        return con.execute(stored_sql, params).fetchall()


def missing_choices(wh: Warehouse, routing_id: str, wanted: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The (view_id, setting) pairs of ``wanted`` without a stored choice of this routing."""
    keys = pa.table({"view_id": [v for v, _ in wanted], "setting": [s for _, s in wanted]},
                    schema=pa.schema([("view_id", pa.string()), ("setting", pa.string())]))
    rows = _absent(wh, keys, "SELECT w.view_id, w.setting FROM wanted w ANTI JOIN grasp_choices c ON c.routing_id = ?"
                             " AND c.view_id = w.view_id AND c.setting = w.setting", [routing_id])
    return [(view, setting) for view, setting in rows]


def missing_picks(wh: Warehouse, pick_version: str, recon_ids: list[str]) -> set[str]:
    """The reconstructions of ``recon_ids`` without a pick row of ``pick_version``."""
    keys = pa.table({"recon_id": recon_ids}, schema=pa.schema([("recon_id", pa.string())]))
    rows = _absent(wh, keys, "SELECT w.recon_id FROM wanted w ANTI JOIN grasp_picks p ON p.recon_id = w.recon_id"
                             " AND p.pick_version = ?", [pick_version])
    return {recon for (recon,) in rows}


def view_reconstructions(wh: Warehouse, view_ids: list[str], models: list[str], registration_version: str
                         ) -> list[dict]:
    """For each view and model (current version): the reconstruction that stands for it (the view's own, or the
    object's for a view-invariant model), its object, and its stored registration (or None)."""
    rows = wh.rows("""
        WITH cells AS (
            SELECT v.view_id, r.* FROM views v JOIN reconstructions r ON r.view_id = v.view_id
            UNION ALL
            SELECT v.view_id, r.* FROM views v JOIN reconstructions r ON r.view_id IS NULL AND r.object_id = v.object_id)
        SELECT c.view_id, c.recon_id, c.object_id, c.model, c.status, c.mesh_uri, g.transform, g.method,
               g.method_version, g.params
        FROM cells c JOIN current_models cm ON cm.model = c.model AND cm.model_version = c.model_version
        LEFT JOIN (SELECT * FROM registrations WHERE method_version = ?
                   QUALIFY row_number() OVER (PARTITION BY recon_id ORDER BY method) = 1) g ON g.recon_id = c.recon_id
        WHERE list_contains(?, c.view_id) AND list_contains(?, c.model)
        ORDER BY c.view_id, c.model""", [registration_version, view_ids, models])
    out = []
    for view, recon, obj, model, status, uri, transform, method, version, params in rows:
        registration = None if method is None else {"transform": transform, "method": method,
                                                    "method_version": version,
                                                    "params": json.loads(params) if params else {}}
        out.append({"view_id": view, "recon_id": recon, "object_id": obj, "model": model, "status": status,
                    "mesh_uri": uri, "registration": registration})
    return out


def view_images(wh: Warehouse, view_ids: list[str]) -> dict[str, str | None]:
    return dict(wh.rows("SELECT view_id, image_uri FROM views WHERE list_contains(?, view_id)", [view_ids]))


# ---------------------------------------------------------------- tables (report and results share them)

def latest_experiment(con: duckdb.DuckDBPyConnection, kind: str) -> tuple | None:
    """(experiment_id, routing_id, params, created_at) of the latest experiment of ``kind``, or None (also for a
    warehouse read before migration 0009 made the table)."""
    if not con.execute("SELECT 1 FROM information_schema.tables WHERE table_name = 'grasp_experiments'").fetchall():
        return None
    rows = con.execute("SELECT experiment_id, routing_id, params, created_at FROM grasp_experiments WHERE kind = ?"
                       " ORDER BY created_at DESC, experiment_id LIMIT 1", [kind]).fetchall()
    return rows[0] if rows else None


def grasp_cells(con: duckdb.DuckDBPyConnection, view_ids: list[str], models: list[str], metrics: list[str]
                ) -> list[tuple]:
    """(object name, view_id, model, metric, value) at current versions for the experiment's views and models."""
    return con.execute("""
        SELECT object_name, view_id, model, metric, value FROM score_long
        WHERE list_contains(?, view_id) AND list_contains(?, model) AND list_contains(?, metric)
        ORDER BY object_name, view_id, model, metric""", [view_ids, models, metrics]).fetchall()


def choices(con: duckdb.DuckDBPyConnection, routing_id: str, view_ids: list[str]) -> list[tuple]:
    """(view_id, setting, chosen) of one routing for the experiment's views."""
    return con.execute("SELECT view_id, setting, chosen FROM grasp_choices WHERE routing_id = ?"
                       " AND list_contains(?, view_id) ORDER BY view_id, setting", [routing_id, view_ids]).fetchall()


def pick_cells(con: duckdb.DuckDBPyConnection, pick_version: str, view_ids: list[str], models: list[str]
               ) -> list[tuple]:
    """(object name, view_id, model, successes, attempts) of the picks of ``pick_version`` on the experiment's views
    (a view-invariant model's one reconstruction per object stands for each of its views)."""
    return con.execute("""
        WITH cells AS (
            SELECT v.view_id, v.object_id, r.recon_id, r.model, r.model_version
            FROM views v JOIN reconstructions r ON r.view_id = v.view_id
            UNION ALL
            SELECT v.view_id, v.object_id, r.recon_id, r.model, r.model_version
            FROM views v JOIN reconstructions r ON r.view_id IS NULL AND r.object_id = v.object_id)
        SELECT o.name, c.view_id, c.model, p.successes, p.attempts
        FROM cells c JOIN current_models cm ON cm.model = c.model AND cm.model_version = c.model_version
        JOIN objects o ON o.object_id = c.object_id
        JOIN grasp_picks p ON p.recon_id = c.recon_id AND p.pick_version = ?
        WHERE list_contains(?, c.view_id) AND list_contains(?, c.model)
        ORDER BY o.name, c.view_id, c.model""", [pick_version, view_ids, models]).fetchall()
