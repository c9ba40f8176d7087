"""One planner per stage: the cells a stage expects that the warehouse does not hold, by ANTI JOIN.

Keys the caller derives (view_id, recon_id: hashes in scout.ids) go in as an Arrow table; keys already
in the warehouse (scores, features) are planned in SQL alone.
"""

from __future__ import annotations

import json

import pyarrow as pa

from warehouse.connect import Warehouse

_STORED_RECONSTRUCTIONS = {False: "SELECT recon_id AS key FROM reconstructions",
                           True: "SELECT recon_id AS key FROM reconstructions WHERE status = 'ok'"}


def _absent(wh: Warehouse, keys: list[str], stored_sql: str) -> list[int]:
    """Indexes of ``keys`` that the ``key`` column of ``stored_sql`` (a constant of this module) lacks."""
    if not keys:
        return []
    expected = pa.table({"i": pa.array(range(len(keys)), pa.int64()), "key": pa.array(keys, pa.string())})
    with wh.connect(read_only=True) as con:
        con.register("expected", expected)
        rows = con.execute(f"SELECT e.i FROM expected e ANTI JOIN ({stored_sql}) s ON s.key = e.key"
                           " ORDER BY e.i").fetchall()
    return [r[0] for r in rows]


def plan_missing_views(wh: Warehouse, expected: list[dict]) -> list[dict]:
    """The expected view cells (dicts with at least view_id) not in ``views``, by view_id."""
    missing = _absent(wh, [c["view_id"] for c in expected], "SELECT view_id AS key FROM views")
    return sorted((expected[i] for i in missing), key=lambda c: c["view_id"])


def plan_missing_reconstructions(wh: Warehouse, expected: list[dict], retry_failed: bool = False) -> list[dict]:
    """The expected cells (dicts with at least recon_id) without a stored row, or with a failed one when
    ``retry_failed``; in the given order."""
    missing = _absent(wh, [c["recon_id"] for c in expected], _STORED_RECONSTRUCTIONS[retry_failed])
    return [expected[i] for i in missing]


def plan_missing_scores(wh: Warehouse, metrics: list[tuple[str, str]], registration_version: str,
                        dataset: str | None = None) -> list[dict]:
    """One row per (reconstruction of a current model version of a valid object, wanted metric version)
    without a score, with its mesh's hash and its stored registration of ``registration_version`` (or None)."""
    wanted = pa.table({"metric": [m for m, _ in metrics], "metric_version": [v for _, v in metrics]},
                      schema=pa.schema([("metric", pa.string()), ("metric_version", pa.string())]))
    with wh.connect(read_only=True) as con:
        con.register("wanted", wanted)
        rows = con.execute("""
            SELECT r.recon_id, r.object_id, r.status, r.mesh_uri, r.mesh_sha256, w.metric, w.metric_version,
                   g.transform, g.method, g.method_version, g.chamfer_before, g.chamfer_after, g.params
            FROM reconstructions r
            JOIN current_models cm ON cm.model = r.model AND cm.model_version = r.model_version
            JOIN objects o ON o.object_id = r.object_id
            CROSS JOIN wanted w
            LEFT JOIN (SELECT * FROM registrations WHERE method_version = ?
                       QUALIFY row_number() OVER (PARTITION BY recon_id ORDER BY method) = 1) g
                   ON g.recon_id = r.recon_id
            ANTI JOIN scores s
                   ON s.recon_id = r.recon_id AND s.metric = w.metric AND s.metric_version = w.metric_version
            WHERE o.valid AND o.mesh_uri IS NOT NULL AND (? IS NULL OR o.dataset = ?)
            ORDER BY r.object_id, r.recon_id, w.metric""", [registration_version, dataset, dataset]).fetchall()
    out = []
    for recon, obj, status, mesh_uri, sha, metric, version, transform, method, method_version, before, after, params \
            in rows:
        registration = None if method is None else {
            "transform": transform, "method": method, "method_version": method_version, "chamfer_before": before,
            "chamfer_after": after, "params": json.loads(params) if params else {}}
        out.append({"recon_id": recon, "object_id": obj, "status": status, "mesh_uri": mesh_uri, "mesh_sha256": sha,
                    "metric": metric, "metric_version": version, "registration": registration})
    return out


def plan_missing_features(wh: Warehouse, extractor: str, extractor_version: str, dataset: str | None = None
                          ) -> list[dict]:
    """Views with an image (of ``dataset``) that lack features of this extractor version, by view_id."""
    return wh.query("""
        SELECT v.view_id, v.image_uri, v.depth_uri, v.mask_uri, v.K, v.cam_to_world, v.elevation
        FROM views v JOIN objects o USING (object_id)
        ANTI JOIN features f ON f.view_id = v.view_id AND f.extractor = ? AND f.extractor_version = ?
        WHERE v.image_uri IS NOT NULL AND (? IS NULL OR o.dataset = ?) ORDER BY v.view_id""",
                    [extractor, extractor_version, dataset, dataset]).to_pylist()


def plan_missing_evaluations(wh: Warehouse, run_id: str, routers: list[str], seeds: list[int]
                             ) -> dict[int, list[str]]:
    """seed -> the routers it still lacks in evaluation run ``run_id`` (a seed's rows land together), in order."""
    wanted = pa.table({"i": pa.array(range(len(routers) * len(seeds)), pa.int64()),
                       "router": pa.array([r for _ in seeds for r in routers], pa.string()),
                       "seed": pa.array([s for s in seeds for _ in routers], pa.int64())})
    with wh.connect(read_only=True) as con:
        con.register("wanted", wanted)
        rows = con.execute("""
            SELECT w.seed, w.router FROM wanted w
            ANTI JOIN (SELECT DISTINCT router, seed FROM evaluations WHERE run_id = ?) e
                   ON e.router = w.router AND e.seed = w.seed
            ORDER BY w.i""", [run_id]).fetchall()
    out: dict[int, list[str]] = {}
    for seed, router in rows:
        out.setdefault(seed, []).append(router)
    return out
