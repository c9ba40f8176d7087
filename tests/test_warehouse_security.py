"""Read paths (`scout sql`, the report, status: Warehouse.query/rows and every read connection) cannot write the
warehouse, write or read any other file, install or load an extension, or change a setting (issue 17), tried
against a warehouse with rows and a stored artifact; read-only opens create nothing."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest

from tasks.artifacts import ArtifactStore
from warehouse import Warehouse
from warehouse.errors import QueryError

SECRET = Path("/etc/hostname")


@pytest.fixture
def wh(data_dir) -> Warehouse:
    wh = Warehouse(data_dir)
    wh.insert("datasets", [{"dataset": "d", "source": "builtin"}])
    wh.insert("objects", [{"object_id": f"o{i}", "dataset": "d", "name": f"n{i}", "valid": True} for i in range(3)])
    ArtifactStore(wh.artifacts_dir).write_bytes(("objects", "mesh.mtl"), b"newmtl original\n")
    return wh


def state(wh: Warehouse) -> tuple:
    """Rows of the warehouse, and every file under the data directory and its parent (path, bytes)."""
    rows = wh.rows("SELECT object_id, name FROM objects ORDER BY 1")
    files = sorted((str(p), p.read_bytes()) for p in wh.data_dir.parent.rglob("*")
                   if p.is_file() and p.name != "warehouse.duckdb")
    return rows, files


# Refused by the SELECT-only check; a locked read connection may run these, and they change nothing that
# persists (a read-only ATTACH of the warehouse itself, session state, no-op maintenance on a read-only file).
SESSION_ONLY = ("USE e", "DETACH warehouse", "CREATE TEMP TABLE", "PREPARE", "SET VARIABLE", "CHECKPOINT", "VACUUM",
                "PIVOT", "SELECT * FROM query(", "SELECT 1; DELETE")


def escapes(wh: Warehouse) -> list[str]:
    """Everything issue 17 tried, and more: writes, file reads and writes, extensions, settings."""
    out = wh.data_dir.parent / "out"
    mtl = wh.artifacts_dir / "objects" / "mesh.mtl"
    other = wh.data_dir.parent / "e.duckdb"
    return [
        # the chain, statement by statement and as one string
        f"ATTACH '{other}' AS e (READ_WRITE)", "USE e", "DETACH warehouse",
        f"ATTACH '{wh.path}' AS w (READ_WRITE)", "DELETE FROM w.objects",
        f"ATTACH '{other}' AS e (READ_WRITE); USE e; DETACH warehouse; ATTACH '{wh.path}' AS w (READ_WRITE); "
        "DELETE FROM w.objects",
        f"ATTACH '{wh.path}' AS w2; USE w2; DETACH warehouse; ATTACH '{wh.path}' AS w3 (READ_WRITE)",
        "ATTACH ':memory:' AS m", "ATTACH 'sqlite:/tmp/x.db' AS s", "ATTACH 'md:' AS md",
        # writing files
        f"COPY (SELECT 'pwned') TO '{mtl}' (FORMAT csv, HEADER false)", f"COPY objects TO '{out}.csv'",
        f"EXPORT DATABASE '{out}'", f"COPY (SELECT 1) TO '{wh.path}.wal'",
        # reading files (the artifact store's too: nothing reads artifacts through SQL)
        f"SELECT * FROM read_text('{SECRET}')", "SELECT * FROM read_csv('/etc/passwd')", "FROM '/etc/passwd'",
        f"SELECT * FROM read_blob('{SECRET}')", "SELECT * FROM glob('/etc/*')",
        "SELECT * FROM sniff_csv('/etc/passwd')",
        f"SELECT * FROM read_json_auto('{SECRET}')", f"SELECT content FROM read_text('{mtl}')",
        "SELECT * FROM read_csv('https://127.0.0.1:9/x.csv')",
        # extensions (downloads) and settings
        "INSTALL httpfs", "LOAD httpfs", "FORCE INSTALL httpfs FROM core", "CREATE SECRET (TYPE s3)",
        "SET enable_external_access = true", "RESET enable_external_access", "SET lock_configuration = false",
        "SET allowed_directories = ['/']", "PRAGMA enable_profiling", "SET profiling_output = '/tmp/p.txt'",
        "CALL enable_logging()",
        # writes to the warehouse itself, and statements hidden in a SELECT or after one
        "DELETE FROM objects", "UPDATE objects SET name = 'x'",
        "INSERT INTO datasets VALUES ('x', 'y', NULL, NULL, NULL)",
        "DROP TABLE objects", "CREATE TABLE t AS SELECT 1", "CREATE TEMP TABLE t AS SELECT 1",
        "CREATE MACRO m() AS 1", "CHECKPOINT", "VACUUM", "PREPARE p AS SELECT 1", "SET VARIABLE v = 1",
        "SELECT 1; DELETE FROM objects", "SELECT * FROM query('DELETE FROM objects')",
        "WITH d AS (DELETE FROM objects RETURNING *) SELECT * FROM d", "PIVOT objects ON name USING count(*)",
    ]


def test_every_escape_is_refused_with_a_scout_error_and_changes_nothing(wh):
    before = state(wh)
    hostname = SECRET.read_text().strip()
    for sql in escapes(wh):
        for call in (wh.query, wh.rows):
            with pytest.raises(QueryError) as err:
                call(sql)
            assert "\n" not in str(err.value), sql  # one line for the CLI
            assert hostname not in str(err.value)
    assert state(wh) == before
    assert not (wh.data_dir.parent / "e.duckdb").exists()


def test_the_read_connection_itself_refuses_files_extensions_and_settings(wh):
    """The lock-down holds without the SELECT-only check: what a read connection executes directly (the report's)."""
    before = state(wh)
    with wh.connect(read_only=True) as con:
        for sql in escapes(wh):
            if sql.startswith(SESSION_ONLY):
                with contextlib.suppress(duckdb.Error):  # may run or not (USE of an unknown catalog fails)
                    con.execute(sql).fetchall()
                continue
            with pytest.raises(duckdb.Error):
                con.execute(sql).fetchall()
        assert con.execute("SELECT current_setting('enable_external_access'), current_setting('lock_configuration')"
                           ).fetchall() == [(False, True)]
        with pytest.raises(duckdb.Error, match="disabled by configuration"):
            con.execute("INSTALL httpfs")  # refused before any download is tried
    assert state(wh) == before


def test_reads_that_scout_needs_still_work(wh):
    assert wh.query("WITH o AS (SELECT * FROM objects) SELECT count(*) AS n FROM o").to_pylist() == [{"n": 3}]
    assert wh.rows("SELECT count(*) FROM objects WHERE name = ?", ["n1"]) == [(1,)]
    assert len(wh.rows("DESCRIBE objects")) > 3 and wh.rows("SHOW TABLES") and wh.rows("SUMMARIZE objects")
    assert wh.rows("FROM stage_counts")
    with pytest.raises(QueryError, match="query failed: .*no_such_table"):
        wh.query("SELECT * FROM no_such_table")


def test_read_only_commands_on_a_missing_data_dir_create_nothing(tmp_path):
    missing = tmp_path / "nope"
    for command in (["sql", "SELECT 1"], ["status"]):
        proc = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(missing), *command],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and "no warehouse at" in proc.stderr, proc.stderr
        assert not missing.exists()
    with pytest.raises(Exception, match="no warehouse at"):
        Warehouse(missing, read_only=True)
    assert not missing.exists()
