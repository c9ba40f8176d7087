"""The small named reads: which objects a stage works on, with what; the queries behind scout's listings
(`datasets list`, `status`, `models list`, evaluate's summary, `show view`); the checks run before any cluster starts."""

from __future__ import annotations

import json

import pyarrow as pa

from warehouse.connect import Warehouse

_OBJECT_COLUMNS = ("o.object_id, o.dataset, o.name, o.category, o.mesh_uri, o.mesh_sha256, o.texture_uri, o.units,"
                   " o.bounding_radius")
_VALID = "o.valid AND o.mesh_uri IS NOT NULL AND (? IS NULL OR o.dataset = ?)"


def _objects(wh: Warehouse, dataset: str | None, limit: int | None, more: str = "", join: str = "",
             where: str = "") -> list[dict]:
    """Valid objects with a mesh (``more`` columns, ``join`` and ``where`` are this module's constants)."""
    rows = wh.query(f"SELECT {_OBJECT_COLUMNS}{more} FROM objects o {join} WHERE {_VALID}{where}"
                    " ORDER BY o.dataset, o.name", [dataset, dataset]).to_pylist()
    return rows[:limit] if limit is not None else rows


def valid_objects(wh: Warehouse, dataset: str | None = None, limit: int | None = None) -> list[dict]:
    """Valid objects with a mesh (optionally of one dataset), in a stable order."""
    return _objects(wh, dataset, limit)


def renderable_objects(wh: Warehouse, dataset: str | None = None, limit: int | None = None) -> list[dict]:
    """Valid objects of datasets whose source has meshes to render (every source but an imported .npz)."""
    return _objects(wh, dataset, limit, join="JOIN datasets d USING (dataset)", where=" AND d.source <> 'npz'")


def bigbird_objects(wh: Warehouse, dataset: str | None = None, limit: int | None = None) -> list[dict]:
    """Valid objects of BigBIRD datasets with their ``source_meta`` and the dataset's ``root_uri``."""
    return _objects(wh, dataset, limit, more=", o.source_meta, d.root_uri", join="JOIN datasets d USING (dataset)",
                    where=" AND d.source = 'bigbird'")


def object_views(wh: Warehouse, dataset: str | None = None) -> dict[str, list[dict]]:
    """object_id -> its rendered or captured views (those with an image), for every valid object."""
    rows = wh.query(f"SELECT v.view_id, v.object_id, v.image_uri, v.depth_uri, v.mask_uri, v.K, v.cam_to_world"
                    f" FROM views v JOIN objects o USING (object_id) WHERE v.image_uri IS NOT NULL AND {_VALID}"
                    f" ORDER BY v.view_id", [dataset, dataset]).to_pylist()
    out: dict[str, list[dict]] = {}
    for row in rows:
        out.setdefault(row["object_id"], []).append(row)
    return out


def dataset_record(wh: Warehouse, dataset: str) -> dict | None:
    """The datasets row of ``dataset`` (source, root_uri, params decoded), or None."""
    rows = wh.query("SELECT source, root_uri, params FROM datasets WHERE dataset = ?", [dataset]).to_pylist()
    if not rows:
        return None
    return {**rows[0], "params": json.loads(rows[0]["params"] or "{}")}


def object_files(wh: Warehouse, dataset: str) -> list[tuple[str, str, dict]]:
    """(mesh_uri, mesh_sha256, source_meta) of every object of ``dataset``."""
    return [(uri, sha, json.loads(meta) if isinstance(meta, str) else (meta or {})) for uri, sha, meta in wh.rows(
        "SELECT mesh_uri, mesh_sha256, source_meta FROM objects WHERE dataset = ?", [dataset])]


def router_run_exists(wh: Warehouse, run_id: str) -> bool:
    return bool(wh.rows("SELECT 1 FROM router_runs WHERE run_id = ?", [run_id]))



def dataset_listing(wh: Warehouse) -> pa.Table:
    """Every dataset with its source, root and object count."""
    return wh.query("SELECT d.dataset, d.source, d.root_uri, count(o.object_id) AS objects FROM datasets d"
                    " LEFT JOIN objects o USING (dataset) GROUP BY ALL ORDER BY d.dataset")


def dataset_names(wh: Warehouse) -> list[str]:
    return [name for (name,) in wh.rows("SELECT dataset FROM datasets ORDER BY dataset")]


def stage_counts(wh: Warehouse) -> pa.Table:
    return wh.query("SELECT * FROM stage_counts")


def invalid_objects(wh: Warehouse) -> pa.Table:
    return wh.query("SELECT * FROM invalid_objects")


def measured_model_costs(wh: Warehouse) -> dict[str, tuple]:
    """model -> (median wall s, median peak MB, runs, failures) of the current model versions."""
    return {r[0]: r[1:] for r in wh.rows(
        "SELECT model, median_wall_s, median_peak_mem_mb, runs, failures FROM model_costs")}


def regret_listing(wh: Warehouse, run_id: str) -> pa.Table:
    """One evaluation run's normalized regret per router and subspace (4 decimals), best first per subspace."""
    return wh.query(
        "SELECT router, subspace, round(normalized_regret, 4) AS normalized_regret, round(normalized_se, 4) AS se,"
        " seeds FROM regret_summary WHERE run_id = ? ORDER BY subspace, normalized_regret", [run_id])


def view_row(wh: Warehouse, view_id: str) -> dict | None:
    """The stored row of one view, or None."""
    rows = wh.query("SELECT * FROM views WHERE view_id = ?", [view_id]).to_pylist()
    return rows[0] if rows else None


def fully_scored_objects(wh: Warehouse, metric: str, dataset: str | None = None) -> list[str]:
    """Object names (one per view) of the views that have a ``metric`` score for every scored model: the rows a
    router trains on once their features exist (warehouse.matrix.load_training_data)."""
    return [name for (name,) in wh.rows("""
        WITH scored AS (SELECT view_id, object_name, model FROM score_long
                        WHERE metric = ? AND (? IS NULL OR dataset = ?))
        SELECT any_value(object_name) FROM scored GROUP BY view_id
        HAVING count(DISTINCT model) = (SELECT count(DISTINCT model) FROM scored) ORDER BY view_id""",
        [metric, dataset, dataset])]


def view_model_scores(wh: Warehouse, metric: str, kind: str, dataset: str, protocol: str, lighting: str) -> pa.Table:
    """Every (view, model) score of one metric over one dataset's views of a protocol and lighting, for models of
    one kind, at the current versions: the per-view table the models' complementarity is read from."""
    return wh.query("""
        SELECT s.object_name, s.view_id, s.elevation, s.azimuth, v.width, s.model, s.value, s.failed
        FROM score_long s JOIN views v ON v.view_id = s.view_id
        WHERE s.metric = ? AND s.kind = ? AND s.dataset = ? AND s.protocol = ? AND s.lighting = ?
        ORDER BY s.object_name, s.elevation, s.azimuth, s.model""", [metric, kind, dataset, protocol, lighting])
