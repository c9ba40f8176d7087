"""Named SQL views: fixed ones from sql_views/*.sql, and per-metric wide score matrices built on demand."""

from __future__ import annotations

import re
from importlib import resources
from typing import TYPE_CHECKING

import duckdb
import pyarrow as pa

from scout.errors import InvalidInputError

if TYPE_CHECKING:
    from warehouse.connect import Warehouse

# The key columns of every wide view; the model columns follow them.
WIDE_KEYS = ("view_id", "object_id", "dataset", "object_name", "category", "protocol", "elevation", "azimuth",
             "lighting")


def create_views(con: duckdb.DuckDBPyConnection) -> None:
    """(Re)create every packaged view; views hold no data, so this is always safe."""
    for entry in sorted(resources.files("warehouse.sql_views").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".sql"):
            con.execute(entry.read_text())


def wide_view_name(metric: str) -> str:
    return "scores_wide_" + re.sub(r"[^a-z0-9]+", "_", metric.lower())


def quote_identifier(name: str) -> str:
    """``name`` as a DuckDB identifier, whatever it holds (case kept; '+', '@', quotes are safe)."""
    return '"' + name.replace('"', '""') + '"'


def quote_literal(value: str) -> str:
    """``value`` as a DuckDB string literal (view definitions cannot take parameters)."""
    return "'" + value.replace("'", "''") + "'"


def _clashes(names: list[str], among: list[str] | None = None) -> list[str]:
    """Which of ``names`` a wide view could not hold as columns beside ``among`` (default: each other): a key
    column's name, or one equal to another but for case (DuckDB column names ignore case)."""
    others = names if among is None else among
    problems = []
    for name in names:
        twins = sorted({o for o in others if o.lower() == name.lower() and o != name})
        if name.lower() in WIDE_KEYS:
            problems.append(f"{name!r} is the name of a key column of the wide score views")
        elif twins:
            problems.append(f"{name!r} and {twins[0]!r} differ only in case (DuckDB column names ignore case)")
    return problems


def check_model_names(con: duckdb.DuckDBPyConnection, models: pa.Table) -> None:
    """Refuse model rows whose names no wide score view could hold as columns, before anything is stored."""
    stored = [m for (m,) in con.execute("SELECT DISTINCT model FROM models").fetchall()]
    incoming = sorted(set(models.column("model").to_pylist()) - set(stored))
    problems = _clashes(incoming, stored + incoming)
    if problems:
        raise InvalidInputError(f"models rows refused: {'; '.join(problems)}; rename the model (nothing of this "
                                f"insert was stored)")


def create_wide_view(con: duckdb.DuckDBPyConnection, metric: str) -> str:
    """One row per view, one column per model (view-invariant models' per-object scores included)."""
    models = [r[0] for r in con.execute(
        "SELECT DISTINCT model FROM score_long WHERE metric = ? ORDER BY kind DESC, model", [metric]).fetchall()]
    problems = _clashes(models)
    if problems:
        raise InvalidInputError(f"cannot build the wide view of {metric!r}: {'; '.join(problems)}")
    name = wide_view_name(metric)
    cols = ", ".join(f"max(value) FILTER (WHERE model = {quote_literal(m)}) AS {quote_identifier(m)}"
                     for m in models) or "NULL AS no_models"
    con.execute(f"""
        CREATE OR REPLACE VIEW {name} AS
        SELECT {", ".join(WIDE_KEYS)}, {cols}
        FROM score_long WHERE metric = {quote_literal(metric)}
        GROUP BY ALL ORDER BY dataset, object_name, protocol, lighting, elevation, azimuth""")
    return name


def refresh_wide_views(wh: Warehouse, metrics: list[str]) -> None:
    """Rebuild the wide views of ``metrics`` (after a score run: their columns are the model list)."""
    with wh.connect() as con:
        for metric in metrics:
            create_wide_view(con, metric)
