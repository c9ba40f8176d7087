"""Planning queries: which cells are expected but not stored (an ANTI JOIN per stage)."""

from __future__ import annotations

import pyarrow as pa

from warehouse.connect import Warehouse


def valid_objects(wh: Warehouse, dataset: str | None = None, limit: int | None = None) -> list[dict]:
    """Valid objects with a mesh (optionally of one dataset), in a stable order."""
    sql = ("SELECT object_id, dataset, name, category, mesh_uri, mesh_sha256, texture_uri, units, bounding_radius"
           " FROM objects WHERE valid AND mesh_uri IS NOT NULL AND (? IS NULL OR dataset = ?)"
           " ORDER BY dataset, name")
    table = wh.query(sql, [dataset, dataset])
    rows = table.to_pylist()
    return rows[:limit] if limit is not None else rows


def missing_views(wh: Warehouse, expected: list[dict]) -> list[dict]:
    """The expected view cells (dicts with at least view_id) whose view_id is not in ``views``."""
    if not expected:
        return []
    incoming = pa.Table.from_pylist(expected)
    with wh.connect(read_only=True) as con:
        con.register("expected", incoming)
        out = con.sql("SELECT e.* FROM expected e ANTI JOIN views v ON v.view_id = e.view_id"
                      " ORDER BY e.view_id").to_arrow_table()
    return out.to_pylist()
