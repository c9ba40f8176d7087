"""Rows of finished tasks that could not be stored because another process held the warehouse past the wait.

Each insert that could not be stored becomes one part, ``<data_dir>/staged/<time>-<pid>-<mode>/<table>.parquet``
(checked rows; written under a temporary name, fsynced, then renamed into place, so a part is whole or absent),
and is stored by the next write connection that opens: later in the same run, or when a rerun opens the
warehouse, before it plans anything, so a rerun never recomputes staged work. A part is loaded in one
transaction and only then removed; loading it twice changes nothing (inserts are keyed by primary key).
"""

from __future__ import annotations

import os
import shutil
import time
import uuid
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from scout.atomic import fsync_dir

STAGED_DIR = "staged"


def staged_dir(data_dir: Path) -> Path:
    return Path(data_dir) / STAGED_DIR


def pending(data_dir: Path) -> list[Path]:
    """Parts not yet stored, oldest first (the order their inserts were made in)."""
    root = staged_dir(data_dir)
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def pending_rows(data_dir: Path) -> int:
    return sum(pq.read_metadata(f).num_rows for part in pending(data_dir) for f in part.glob("*.parquet"))


def stage(data_dir: Path, tables: dict[str, pa.Table], on_conflict: str) -> Path:
    """Write one insert's checked rows as a part; returns its folder."""
    root = staged_dir(data_dir)
    root.mkdir(parents=True, exist_ok=True)
    name = f"{time.time_ns():020d}-{os.getpid()}-{on_conflict}"
    tmp = root / f".tmp-{name}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        for table, data in tables.items():
            path = tmp / f"{table}.parquet"
            pq.write_table(data, path)
            with open(path, "rb") as fh:
                os.fsync(fh.fileno())
        fsync_dir(tmp)
        os.rename(tmp, root / name)
        fsync_dir(root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return root / name


def load_staged(con: duckdb.DuckDBPyConnection, data_dir: Path) -> int:
    """Store every pending part (each in its own transaction, oldest first); returns the rows they held."""
    from warehouse.write import insert_many

    rows = 0
    for part in pending(data_dir):
        on_conflict = part.name.rsplit("-", 1)[1]
        tables = {f.stem: pq.read_table(f) for f in sorted(part.glob("*.parquet"))}
        insert_many(con, tables, on_conflict)
        rows += sum(t.num_rows for t in tables.values())
        done = part.with_name(f".loaded-{part.name}")
        os.rename(part, done)  # atomic: a crash here leaves the part pending, and loading it again is a no-op
        shutil.rmtree(done)
    return rows
