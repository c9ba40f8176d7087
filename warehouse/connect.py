"""Open the warehouse file, apply numbered forward-only migrations, and run parameterized SQL.

DuckDB allows one writing process per file, so only the flow process writes; a write connection is held only
while writing, so other processes (`scout sql`, the duckdb CLI) can read in between. A blocked open waits
(warehouse/locks.py); rows that still cannot be stored are staged and stored later (warehouse/staging.py).
Read connections are locked down: no file or network access, no configuration changes, one SELECT at a time.
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager
from importlib import resources
from importlib.abc import Traversable
from pathlib import Path
from typing import Iterator, Sequence

import duckdb
import pyarrow as pa

from schemas.rows import Row
from scout.errors import InvalidInputError
from warehouse import staging
from warehouse.errors import QueryError, WarehouseError, WarehouseLockedError
from warehouse.locks import connect_waiting, notice
from warehouse.storage import (STORAGE_VERSION, digest, finish_rewrite, interrupted_rewrite, rewrite_compatible,
                               too_new)
from warehouse.views import create_views

__all__ = ["Warehouse", "WarehouseError", "WarehouseLockedError", "QueryError", "default_data_dir", "migrations"]

_MIGRATION_NAME = re.compile(r"^(\d{4})_([a-z0-9_]+)\.sql$")
_COMMON = {"autoinstall_known_extensions": False, "autoload_known_extensions": False}
# What a read connection may not do (DuckDB 2.0.1, tests/test_warehouse_security.py tries each): touch any file
# but the warehouse's own (read_csv/read_text/glob/COPY TO/EXPORT/ATTACH/INSTALL), load an extension, or change a
# setting (SET/RESET/PRAGMA, which could turn the rest back on: lock_configuration, set once connected, freezes all).
READ_CONFIG = {**_COMMON, "enable_external_access": False}
WRITE_CONFIG = {**_COMMON, "storage_compatibility_version": STORAGE_VERSION}
_SESSION = "SET enable_progress_bar = false"  # a local option (not settable at connect): no bars on stdout
# The one statement type a read query may be: SELECT (with WITH, FROM-first, VALUES, DESCRIBE, SHOW, SUMMARIZE).
_READ_STATEMENTS = {duckdb.StatementType.SELECT}


def default_data_dir() -> Path:
    """``$SCOUT_DATA_DIR`` or ``./scout-data``."""
    return Path(os.environ.get("SCOUT_DATA_DIR", "scout-data")).resolve()


def migrations(source: Traversable | Path | None = None) -> list[tuple[int, str, str]]:
    """(number, name, sql) of every migration in ``source`` (default: the packaged ones), in order."""
    folder = source if source is not None else resources.files("schemas.migrations")
    found = []
    for entry in folder.iterdir():
        match = _MIGRATION_NAME.match(entry.name)
        if match:
            found.append((int(match.group(1)), match.group(2), entry.read_text()))
    found.sort()
    numbers = [n for n, _, _ in found]
    if numbers != list(range(1, len(numbers) + 1)):
        raise WarehouseError(f"migrations must be numbered 0001.. without gaps, found {numbers}")
    return found


def apply_migrations(con: duckdb.DuckDBPyConnection, found: list[tuple[int, str, str]]) -> None:
    """Apply the migrations not yet recorded, each with its record in one transaction (all of it or none)."""
    con.execute("CREATE TABLE IF NOT EXISTS schema_migrations (version INTEGER PRIMARY KEY, name VARCHAR,"
                " applied_at TIMESTAMP DEFAULT current_timestamp)")
    applied = {row[0] for row in con.execute("SELECT version FROM schema_migrations").fetchall()}
    for number, name, sql in found:
        if number in applied:
            continue
        con.execute("BEGIN TRANSACTION")
        try:
            con.execute(sql)
            con.execute("INSERT INTO schema_migrations (version, name) VALUES (?, ?)", [number, name])
            con.execute("COMMIT")
        except Exception as exc:
            con.execute("ROLLBACK")
            raise WarehouseError(f"migration {number:04d}_{name} failed (the warehouse stays at the version before "
                                 f"it): {exc}") from exc


def check_read_query(con: duckdb.DuckDBPyConnection, sql: str) -> None:
    """Refuse anything but one SELECT statement, before it runs."""
    try:
        statements = con.extract_statements(sql)
    except duckdb.Error as exc:
        raise QueryError(f"query failed: {str(exc).splitlines()[0]}") from None
    if len(statements) != 1:
        raise QueryError(f"give one SQL statement per query, not {len(statements)}")
    kind = statements[0].type
    if kind not in _READ_STATEMENTS:
        raise QueryError(f"the warehouse is read-only here: a {kind.name} statement is refused (queries may only "
                         f"SELECT; scout's stages are what write it)")


class Warehouse:
    """The warehouse of one data directory: ``<data_dir>/warehouse.duckdb`` and ``<data_dir>/artifacts``.

    ``read_only=True`` never creates anything: it needs an existing warehouse.
    """

    def __init__(self, data_dir: Path | str | None = None, read_only: bool = False):
        self.data_dir = Path(data_dir).resolve() if data_dir else default_data_dir()
        self.path = self.data_dir / "warehouse.duckdb"
        self.artifacts_dir = self.data_dir / "artifacts"
        self.read_only = read_only
        if read_only:
            if not self.path.is_file():
                raise WarehouseError(f"no warehouse at {self.path}: run `scout init` (or pass --data-dir)")
            return
        self.artifacts_dir.mkdir(parents=True, exist_ok=True)
        with self.connect() as con:
            if not too_new(con):
                if (kept := interrupted_rewrite(self.path)) is not None:
                    finish_rewrite(con, self.path, kept)
                self._bring_up_to_date(con)
                return
            # a file in a newer storage format (warehouse/storage.py): rewritten, then reopened and compared
            notice(f"rewriting {self.path} at storage version {STORAGE_VERSION} so DuckDB 1.x CLIs can open it")
            expected = digest(con, con.execute("SELECT current_database()").fetchall()[0][0])
            rewrite_compatible(con, self.path)
        with self.connect() as con:
            finish_rewrite(con, self.path, expected)
            self._bring_up_to_date(con)

    def _bring_up_to_date(self, con: duckdb.DuckDBPyConnection) -> None:
        """Migrations, the named views, and rows an earlier run staged."""
        apply_migrations(con, migrations())
        create_views(con)
        self._load_staged(con)

    def _load_staged(self, con: duckdb.DuckDBPyConnection) -> None:
        stored = staging.load_staged(con, self.data_dir)
        if stored:
            notice(f"stored {stored} staged rows of an earlier run that found the warehouse locked")

    @contextmanager
    def connect(self, read_only: bool | None = None, wait_s: float | None = None
                ) -> Iterator[duckdb.DuckDBPyConnection]:
        """A short-lived connection; waits (``wait_s``, default $SCOUT_LOCK_WAIT_S) while another process holds
        the file's lock. Read connections get READ_CONFIG."""
        ro = self.read_only if read_only is None else read_only
        if ro and not self.path.is_file():
            raise WarehouseError(f"no warehouse at {self.path}: run `scout init` (or pass --data-dir)")
        con = connect_waiting(self.path, ro, READ_CONFIG if ro else WRITE_CONFIG, wait_s)
        try:
            if not con.execute("SELECT current_setting('lock_configuration')").fetchall()[0][0]:
                con.execute(_SESSION)  # (a read connection beside an open one shares its locked instance)
                if ro:
                    con.execute("SET lock_configuration = true")
            yield con
        finally:
            con.close()

    def schema_version(self) -> int:
        with self.connect(read_only=True) as con:
            return con.execute("SELECT max(version) FROM schema_migrations").fetchall()[0][0]

    def query(self, sql: str, params: Sequence | dict | None = None) -> pa.Table:
        """Run one read query (a SELECT; anything else is refused) and return an Arrow table."""
        with self.connect(read_only=True) as con:
            check_read_query(con, sql)
            try:
                return con.sql(sql, params=params or None).to_arrow_table()
            except duckdb.Error as exc:
                raise QueryError(f"query failed: {str(exc).splitlines()[0]}") from None

    def rows(self, sql: str, params: Sequence | dict | None = None) -> list[tuple]:
        """Run one read query (a SELECT) and return its rows as tuples."""
        with self.connect(read_only=True) as con:
            check_read_query(con, sql)
            try:
                return con.execute(sql, params or []).fetchall()
            except duckdb.Error as exc:
                raise QueryError(f"query failed: {str(exc).splitlines()[0]}") from None

    def insert(self, table: str, rows: Sequence[Row | dict] | pa.Table, on_conflict: str = "nothing") -> int:
        """Insert rows (checked against the table's row model) in one transaction; existing keys are kept
        (``nothing``) or replaced (``update``). Returns the number of rows the table gained or changed."""
        return self.insert_many({table: rows}, on_conflict).get(table, 0)

    def insert_many(self, batches: dict, on_conflict: str = "nothing") -> dict[str, int]:
        """Insert into several tables in one transaction (all or nothing). Rows that cannot be stored because
        another process holds the warehouse past the wait are staged durably and stored by the next write
        open (this run's or a rerun's); the counts then are the staged rows."""
        from warehouse.write import check_conflict_mode, insert_prepared, prepare
        check_conflict_mode(on_conflict)
        prepared = {t: d for t, rows in batches.items() if (d := prepare(t, rows)).num_rows}
        if not prepared:
            return {}
        waiting = staging.pending(self.data_dir)  # once staging, try once per insert instead of waiting each time
        try:
            with self.connect(read_only=False, wait_s=0 if waiting else None) as con:
                self._load_staged(con)
                return insert_prepared(con, prepared, on_conflict)
        except WarehouseLockedError as exc:
            part = staging.stage(self.data_dir, prepared, on_conflict)
            rows = sum(d.num_rows for d in prepared.values())
            if not waiting:
                notice(f"{exc.holder} still holds the warehouse: staging finished rows in {part.parent} (this "
                       f"batch: {rows}); they are stored once the lock frees, by this run or the next one")
            return {t: d.num_rows for t, d in prepared.items()}

    def store_staged(self, wait_s: float | None = None) -> int:
        """Store every staged part now (waiting for the lock); raise WarehouseLockedError saying how to resume."""
        if not staging.pending(self.data_dir):
            return 0
        rows = staging.pending_rows(self.data_dir)
        try:
            with self.connect(read_only=False, wait_s=wait_s) as con:
                return staging.load_staged(con, self.data_dir)
        except WarehouseLockedError as exc:
            raise WarehouseLockedError(
                f"{exc}: {rows} rows of finished work could not be stored; they are kept in "
                f"{staging.staged_dir(self.data_dir)} and stored first by the next run: close that connection, then "
                f"rerun the same command (it resumes: nothing staged or stored is computed again)",
                exc.holder) from None

    def execute(self, sql: str, params: Sequence | dict | None = None) -> None:
        """Run one write statement (parameterized) in its own transaction."""
        if self.read_only:
            raise InvalidInputError("this warehouse was opened read-only")
        with self.connect(read_only=False) as con:
            con.execute(sql, params or [])
