"""Idempotent inserts keyed by each table's primary key (dbt-style: re-running is always safe)."""

from __future__ import annotations

import json

import duckdb
import numpy as np
import pyarrow as pa

from scout.errors import InvalidInputError


def table_columns(con: duckdb.DuckDBPyConnection, table: str) -> dict[str, str]:
    """Column name -> DuckDB type of a table in the main schema (also validates that it exists)."""
    cols = con.execute(
        "SELECT column_name, data_type FROM information_schema.columns WHERE table_schema = 'main'"
        " AND table_name = ? ORDER BY ordinal_position", [table]).fetchall()
    if not cols:
        raise InvalidInputError(f"unknown warehouse table {table!r}")
    return dict(cols)


def _cell(value: object, dtype: str) -> object:
    if dtype == "JSON" and value is not None and not isinstance(value, str):
        return json.dumps(value, sort_keys=True, default=str)
    if isinstance(value, np.ndarray):
        return value.astype(float).ravel().tolist() if dtype.startswith("DOUBLE") else value.ravel().tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _to_arrow(rows: list[dict], columns: dict[str, str]) -> pa.Table:
    unknown = sorted({k for row in rows for k in row} - set(columns))
    if unknown:
        raise InvalidInputError(f"rows carry columns the table does not have: {unknown}")
    names = [c for c in columns if any(c in row for row in rows)]
    return pa.Table.from_pylist([{c: _cell(row.get(c), columns[c]) for c in names} for row in rows])


def insert_rows(con: duckdb.DuckDBPyConnection, table: str, rows: list[dict] | pa.Table,
                on_conflict: str = "nothing") -> int:
    """Insert ``rows`` into ``table`` (inside the caller's transaction); returns rows added or replaced."""
    if on_conflict not in ("nothing", "update"):
        raise InvalidInputError(f"on_conflict must be 'nothing' or 'update', not {on_conflict!r}")
    columns = table_columns(con, table)
    data = rows if isinstance(rows, pa.Table) else _to_arrow(rows, columns)
    if data.num_rows == 0:
        return 0
    col_list = ", ".join(f'"{c}"' for c in data.column_names)  # names validated against the table above
    verb = "INSERT OR IGNORE" if on_conflict == "nothing" else "INSERT OR REPLACE"
    con.register("_incoming", data)
    try:
        before = con.execute(f'SELECT count(*) FROM "{table}"').fetchall()[0][0]
        con.execute(f'{verb} INTO "{table}" ({col_list}) SELECT {col_list} FROM _incoming')
        after = con.execute(f'SELECT count(*) FROM "{table}"').fetchall()[0][0]
    finally:
        con.unregister("_incoming")
    return after - before if on_conflict == "nothing" else data.num_rows


def insert_many(con: duckdb.DuckDBPyConnection, batches: dict[str, list[dict] | pa.Table],
                on_conflict: str = "nothing") -> dict[str, int]:
    """Insert into several tables in ONE transaction: all rows land, or none do."""
    con.execute("BEGIN TRANSACTION")
    try:
        counts = {table: insert_rows(con, table, rows, on_conflict) for table, rows in batches.items()
                  if (rows.num_rows if isinstance(rows, pa.Table) else len(rows))}
        con.execute("COMMIT")
    except Exception:
        con.execute("ROLLBACK")
        raise
    return counts
