"""The warehouse file's storage format: written at STORAGE_VERSION, which the duckdb 2.x library and the 1.x DuckDB
CLIs (1.4 LTS, 1.5: the newest `duckdb-cli` on the package index) all read, so anyone can open it with the plain CLI.

DuckDB keeps a file at the format it was created with; a file written in a newer one (duckdb 2.0's default) is
rewritten forward-compatibly on the next write open: copied into a new file at STORAGE_VERSION, every table
compared with the original (row count and an order-free hash of all rows), and swapped in with one atomic
rename while the original is kept under a second name (a hard link) until the swapped file has been reopened
and compared again; any failure leaves the original in place.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import duckdb

from scout.atomic import fsync_dir
from warehouse.errors import WarehouseError

STORAGE_VERSION = "v1.4.0"
COPY_SUFFIX = ".compat-copy"
BACKUP_SUFFIX = ".before-compat"


def _version_tuple(tag: str) -> tuple[int, ...]:
    match = re.match(r"v?(\d+)\.(\d+)\.(\d+)", tag or "")
    if not match:
        raise WarehouseError(f"unreadable DuckDB storage version {tag!r}")
    return tuple(int(g) for g in match.groups())


def storage_version(con: duckdb.DuckDBPyConnection, database: str | None = None) -> str:
    """The storage format tag ('v1.4.0+') of ``database`` (default: the connection's own)."""
    name = database or con.execute("SELECT current_database()").fetchall()[0][0]
    rows = con.execute("SELECT tags['storage_version'] FROM duckdb_databases() WHERE database_name = ?",
                       [name]).fetchall()
    return rows[0][0] if rows and rows[0][0] else ""


def too_new(con: duckdb.DuckDBPyConnection) -> bool:
    """Whether the open warehouse is written in a format newer than STORAGE_VERSION."""
    return _version_tuple(storage_version(con)) > _version_tuple(STORAGE_VERSION)


def digest(con: duckdb.DuckDBPyConnection, database: str) -> dict[str, tuple]:
    """Per base table of ``database``: (row count, order-free hash of its rows); and the names of its views."""
    tables = [t for (t,) in con.execute(
        "SELECT table_name FROM duckdb_tables() WHERE database_name = ? AND schema_name = 'main' ORDER BY 1",
        [database]).fetchall()]
    found: dict[str, tuple] = {}
    for table in tables:  # names come from the catalog, quoted for DuckDB
        quoted = '"' + table.replace('"', '""') + '"'
        db = '"' + database.replace('"', '""') + '"'
        found[table] = tuple(con.execute(f"SELECT count(*), bit_xor(hash(t)) FROM {db}.main.{quoted} t").fetchall()[0])
    for (name,) in con.execute("SELECT view_name FROM duckdb_views() WHERE database_name = ? AND NOT internal",
                               [database]).fetchall():
        found["view " + name] = ()
    return found


def rewrite_compatible(con: duckdb.DuckDBPyConnection, path: Path) -> None:
    """Rewrite the warehouse ``con`` holds open for writing (at ``path``) at STORAGE_VERSION; see the module doc.

    The swap happens while ``con`` still holds the file's write lock, so no other writer slips in between;
    the caller closes ``con`` and reopens ``path`` afterwards, then calls ``finish_rewrite``.
    """
    path = Path(path)
    copy, backup = path.with_name(path.name + COPY_SUFFIX), path.with_name(path.name + BACKUP_SUFFIX)
    for leftover in (copy, copy.with_name(copy.name + ".wal"), backup):
        leftover.unlink(missing_ok=True)  # a rewrite that stopped before its swap left only these
    source = con.execute("SELECT current_database()").fetchall()[0][0]
    literal = str(copy).replace("'", "''")
    con.execute(f"ATTACH '{literal}' AS scout_compat (STORAGE_VERSION '{STORAGE_VERSION}')")
    try:
        con.execute(f'COPY FROM DATABASE "{source}" TO scout_compat')
        if digest(con, "scout_compat") != digest(con, source):
            raise WarehouseError(f"the copy of {path} at storage {STORAGE_VERSION} differs from the original; "
                                 f"the original is kept")
        version = storage_version(con, "scout_compat")
    finally:
        con.execute("DETACH scout_compat")
    if _version_tuple(version) > _version_tuple(STORAGE_VERSION):
        copy.unlink(missing_ok=True)
        raise WarehouseError(f"DuckDB wrote the copy of {path} at {version}, not {STORAGE_VERSION}")
    con.execute("CHECKPOINT")  # nothing of the original may wait in a WAL beside the swapped-in file
    os.link(path, backup)
    os.replace(copy, path)
    fsync_dir(path.parent)


def interrupted_rewrite(path: Path) -> dict[str, tuple] | None:
    """The digest of the original a rewrite kept (it stopped after its swap, before its check), or None."""
    backup = Path(path).with_name(Path(path).name + BACKUP_SUFFIX)
    if not backup.exists():
        return None
    con = duckdb.connect(str(backup), read_only=True)
    try:
        return digest(con, con.execute("SELECT current_database()").fetchall()[0][0])
    finally:
        con.close()


def finish_rewrite(con: duckdb.DuckDBPyConnection, path: Path, expected: dict[str, tuple]) -> None:
    """After the swap: compare the reopened file with the original's digest, then drop the kept original."""
    path = Path(path)
    backup = path.with_name(path.name + BACKUP_SUFFIX)
    if not backup.exists():
        return
    database = con.execute("SELECT current_database()").fetchall()[0][0]
    if digest(con, database) != expected:
        raise WarehouseError(f"{path} differs from its original after the storage rewrite; the original is kept "
                             f"at {backup}: close every connection and move it back")
    backup.unlink()
    fsync_dir(path.parent)
