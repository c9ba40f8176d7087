"""Replace objects that a catalog re-read found changed on disk: their new row in, and every row derived from the old
mesh out (views, reconstructions, registrations, scores, features), in one transaction.

Derived keys come from the object id, not the mesh, so rows of the old mesh would otherwise pass for the new mesh's
and no stage would recompute them. Dropped rows become missing cells that the next stages compute again (their
artifact files have the same names and are overwritten). Router runs and evaluations keep their rows: they record
what was trained and evaluated then, under the fingerprint of the data of then.
"""

from __future__ import annotations

from typing import Sequence

from schemas.rows import Row
from warehouse.connect import Warehouse
from warehouse.write import insert_rows, prepare

GEOMETRY = ("mesh_uri", "mesh_sha256", "texture_uri", "units")  # what every derived row depends on
RECORD = (*GEOMETRY, "valid", "error")

# Rows derived from an object's mesh, deepest first; each statement takes the object_id once.
_DERIVED = (
    ("scores", "DELETE FROM scores WHERE recon_id IN (SELECT recon_id FROM reconstructions WHERE object_id = ?)"),
    ("registrations",
     "DELETE FROM registrations WHERE recon_id IN (SELECT recon_id FROM reconstructions WHERE object_id = ?)"),
    ("reconstructions", "DELETE FROM reconstructions WHERE object_id = ?"),
    ("features", "DELETE FROM features WHERE view_id IN (SELECT view_id FROM views WHERE object_id = ?)"),
    ("views", "DELETE FROM views WHERE object_id = ?"),
)


def _as_dict(row: Row | dict) -> dict:
    return row.to_row() if isinstance(row, Row) else dict(row)


def changed_objects(wh: Warehouse, rows: Sequence[Row | dict]) -> list[tuple[dict, bool]]:
    """(new row, whether its geometry changed) for each row whose stored object differs in file, units or
    validity; rows of objects not stored yet are not listed."""
    new = {r["object_id"]: r for r in map(_as_dict, rows)}
    if not new:
        return []
    stored = wh.query(f"SELECT object_id, {', '.join(RECORD)} FROM objects WHERE object_id IN "
                      f"(SELECT unnest(?::VARCHAR[]))", [list(new)]).to_pylist()
    out = []
    for old in stored:
        row = new[old["object_id"]]
        if any(old[k] != row.get(k) for k in RECORD):
            out.append((row, any(old[k] != row.get(k) for k in GEOMETRY)))
    return out


def replace_objects(wh: Warehouse, changed: Sequence[tuple[dict, bool]]) -> dict[str, dict[str, int]]:
    """Store each changed row in place of the old one, dropping the derived rows of those whose geometry changed;
    returns object name -> {table: rows dropped} (empty for a row whose geometry is unchanged)."""
    if not changed:
        return {}
    dropped: dict[str, dict[str, int]] = {}
    with wh.connect(read_only=False) as con:
        data = prepare("objects", [row for row, _ in changed])
        con.execute("BEGIN TRANSACTION")
        try:
            for row, geometry in changed:
                counts = {}
                for table, sql in _DERIVED if geometry else ():
                    counts[table] = con.execute(sql, [row["object_id"]]).fetchall()[0][0]
                dropped[row["name"]] = {t: n for t, n in counts.items() if n}
                con.execute("DELETE FROM objects WHERE object_id = ?", [row["object_id"]])
            insert_rows(con, "objects", data)
            con.execute("COMMIT")
        except Exception:
            con.execute("ROLLBACK")
            raise
    return dropped
