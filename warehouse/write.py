"""Idempotent inserts keyed by each table's primary key (dbt-style: re-running is always safe); every row is
checked against its table's row model first, so a bad row stores nothing of its transaction."""

from __future__ import annotations

import json
from typing import Sequence

import duckdb
import pyarrow as pa

from schemas.columns import columns as model_columns
from schemas.rows import ROW_MODELS, Row
from scout.errors import InvalidInputError
from warehouse.validate import validate_arrow, validate_rows
from warehouse.views import check_model_names

Rows = Sequence[Row | dict] | pa.Table


def table_columns(con: duckdb.DuckDBPyConnection, table: str) -> dict[str, str]:
    """Column name -> DuckDB type of a table in the main schema (also validates that it exists)."""
    cols = con.execute(
        "SELECT column_name, data_type FROM information_schema.columns WHERE table_schema = 'main'"
        " AND table_name = ? ORDER BY ordinal_position", [table]).fetchall()
    if not cols:
        raise InvalidInputError(f"unknown warehouse table {table!r}")
    return dict(cols)


def _cell(value: object, dtype: str) -> object:
    """A checked row's value as Arrow takes it: JSON columns encoded (numpy scalars inside them as text)."""
    if dtype == "JSON" and value is not None and not isinstance(value, str):
        return json.dumps(value, sort_keys=True, default=str)
    return value


def _to_arrow(rows: list[dict], columns: dict[str, str]) -> pa.Table:
    names = [c for c in columns if any(c in row for row in rows)]
    return pa.Table.from_pylist([{c: _cell(row.get(c), columns[c]) for c in names} for row in rows])


def prepare(table: str, rows: Rows) -> pa.Table:
    """``rows`` checked against the table's row model, as an Arrow table of the columns they set (no connection:
    rows are checked before a write lock is taken, and can be staged while another process holds it)."""
    if table not in ROW_MODELS:
        raise InvalidInputError(f"unknown warehouse table {table!r}: tables are {sorted(ROW_MODELS)}")
    if isinstance(rows, pa.Table):
        validate_arrow(table, rows)
        return rows
    sql_types = {name: col.sql for name, col in model_columns(ROW_MODELS[table]).items()}
    return _to_arrow(validate_rows(table, rows), sql_types)


def insert_rows(con: duckdb.DuckDBPyConnection, table: str, data: pa.Table, on_conflict: str = "nothing") -> int:
    """Insert prepared rows into ``table`` (inside the caller's transaction); returns rows added or replaced."""
    if data.num_rows == 0:
        return 0
    col_list = ", ".join(f'"{c}"' for c in data.column_names)  # names validated against the table's model
    verb = "INSERT OR IGNORE" if on_conflict == "nothing" else "INSERT OR REPLACE"
    con.register("_incoming", data)
    try:
        before = con.execute(f'SELECT count(*) FROM "{table}"').fetchall()[0][0]
        con.execute(f'{verb} INTO "{table}" ({col_list}) SELECT {col_list} FROM _incoming')
        after = con.execute(f'SELECT count(*) FROM "{table}"').fetchall()[0][0]
    finally:
        con.unregister("_incoming")
    return after - before if on_conflict == "nothing" else data.num_rows


def check_conflict_mode(on_conflict: str) -> None:
    if on_conflict not in ("nothing", "update"):
        raise InvalidInputError(f"on_conflict must be 'nothing' or 'update', not {on_conflict!r}")


def insert_prepared(con: duckdb.DuckDBPyConnection, prepared: dict[str, pa.Table], on_conflict: str = "nothing"
                    ) -> dict[str, int]:
    """Insert rows already checked by ``prepare`` into several tables in ONE transaction: all land or none do."""
    check_conflict_mode(on_conflict)
    con.execute("BEGIN TRANSACTION")
    try:
        if "models" in prepared:
            check_model_names(con, prepared["models"])
        counts = {table: insert_rows(con, table, data, on_conflict) for table, data in prepared.items()}
        con.execute("COMMIT")
    except Exception:
        con.execute("ROLLBACK")
        raise
    return counts


def insert_many(con: duckdb.DuckDBPyConnection, batches: dict[str, Rows], on_conflict: str = "nothing"
                ) -> dict[str, int]:
    """Check every row of every table first, then insert them all in one transaction (all or nothing)."""
    check_conflict_mode(on_conflict)
    prepared = {table: prepare(table, rows) for table, rows in batches.items()
                if (rows.num_rows if isinstance(rows, pa.Table) else len(rows))}
    return insert_prepared(con, prepared, on_conflict)
