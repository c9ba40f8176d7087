"""An interrupted migration leaves the warehouse at the old or the new schema version, never between (issue 17):
a migration that fails midway, and kill -9 of a process while it migrates. Test migrations, not the real ones."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest

from warehouse.connect import WRITE_CONFIG, apply_migrations, migrations
from warehouse.errors import WarehouseError

REPO = Path(__file__).resolve().parents[1]
FIRST = "CREATE TABLE a (i INTEGER PRIMARY KEY); INSERT INTO a SELECT range FROM range(10);"


def folder(tmp_path: Path, second: str) -> Path:
    path = tmp_path / "migrations"
    path.mkdir(exist_ok=True)
    (path / "0001_first.sql").write_text(FIRST)
    (path / "0002_second.sql").write_text(second)
    return path


def state(db: Path) -> tuple[list[int], set[str]]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        versions = [v for (v,) in con.execute("SELECT version FROM schema_migrations ORDER BY 1").fetchall()]
        tables = {t for (t,) in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
        return versions, tables
    finally:
        con.close()


def test_a_migration_failing_midway_leaves_the_previous_version(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    bad = folder(tmp_path, "CREATE TABLE b (j INTEGER); INSERT INTO b VALUES (1); ALTER TABLE a ADD COLUMN k INTEGER;"
                           " INSERT INTO a VALUES (3, NULL);")  # the last statement breaks a's primary key
    con = duckdb.connect(str(db), config=WRITE_CONFIG)
    with pytest.raises(WarehouseError, match="migration 0002_second failed .*stays at the version before"):
        apply_migrations(con, migrations(bad))
    con.close()
    versions, tables = state(db)
    assert versions == [1] and tables == {"a", "schema_migrations"}  # nothing of 0002: not b, not a's new column
    con = duckdb.connect(str(db), config=WRITE_CONFIG)
    assert con.execute("SELECT count(*), max(i) FROM a").fetchall() == [(10, 9)]
    columns = con.execute("SELECT column_name FROM duckdb_columns() WHERE table_name = 'a'").fetchall()
    assert columns == [("i",)]
    apply_migrations(con, migrations(folder(tmp_path, "CREATE TABLE b (j INTEGER); INSERT INTO b VALUES (1);")))
    con.close()
    assert state(db) == ([1, 2], {"a", "b", "schema_migrations"})


MIGRATE = """
import sys, duckdb
from pathlib import Path
from warehouse.connect import WRITE_CONFIG, apply_migrations, migrations
con = duckdb.connect(sys.argv[1], config=WRITE_CONFIG)
found = migrations(Path(sys.argv[2]))
print('migrating', flush=True)
apply_migrations(con, found)
print('done', flush=True)
"""
SLOW = ("CREATE TABLE big AS SELECT range AS i, md5(range::VARCHAR) AS s FROM range(600000);"
        " CREATE TABLE big2 AS SELECT i, s || s AS s FROM big; UPDATE a SET i = i + 100;")


def test_kill_9_during_a_migration_leaves_the_old_or_the_new_version(tmp_path):
    source = folder(tmp_path, SLOW)
    seen = set()
    for delay in (0.2, 0.8):
        db = tmp_path / f"kill-{delay}.duckdb"
        con = duckdb.connect(str(db), config=WRITE_CONFIG)
        apply_migrations(con, migrations(source)[:1])
        con.close()
        proc = subprocess.Popen([sys.executable, "-c", MIGRATE, str(db), str(source)], cwd=REPO, stdout=subprocess.PIPE,
                                text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
        assert proc.stdout.readline().strip() == "migrating"
        time.sleep(delay)
        finished = proc.poll() is not None
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        versions, tables = state(db)
        con = duckdb.connect(str(db), read_only=True)
        shifted = con.execute("SELECT min(i) FROM a").fetchall()[0][0]
        if versions == [1]:  # killed inside the migration's transaction: none of it
            assert tables == {"a", "schema_migrations"} and shifted == 0
        else:
            assert versions == [1, 2] and {"big", "big2"} <= tables and shifted == 100
            assert con.execute("SELECT count(*) FROM big2").fetchall() == [(600000,)]
        con.close()
        seen.add((len(versions), finished))
        con = duckdb.connect(str(db), config=WRITE_CONFIG)
        apply_migrations(con, migrations(source))  # the rerun completes it
        assert con.execute("SELECT (SELECT min(i) FROM a), (SELECT count(*) FROM big2)").fetchall() == [(100, 600000)]
        con.close()
    assert (1, False) in seen, seen  # at least one kill landed mid-migration
