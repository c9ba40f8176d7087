"""The warehouse file opens in the plain DuckDB 1.x CLI (`duckdb-cli`, pinned in pyproject.toml): new files are
written at storage version v1.4.0, a file in duckdb 2.0's newer format is rewritten forward-compatibly on the next
write open (same rows, original kept until verified), and a rewrite killed at any point leaves a usable file."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import duckdb

from test_old_warehouse import old  # noqa: F401 (the fixture: a warehouse built by scout's flows, duckdb 2.0 format)
from warehouse import Warehouse
from warehouse.connect import apply_migrations, migrations
from warehouse.views import WIDE_KEYS
from warehouse.storage import BACKUP_SUFFIX, COPY_SUFFIX, STORAGE_VERSION, digest, storage_version

REPO = Path(__file__).resolve().parents[1]


def duckdb_cli() -> Path:
    spec = importlib.util.find_spec("duckdb_cli")
    assert spec is not None and spec.origin, "duckdb-cli (pinned in pyproject.toml) is not installed: run `make setup`"
    return Path(spec.origin).parent / "duckdb"


def cli(path: Path, sql: str) -> list[list[str]]:
    """Rows of ``sql`` run by the DuckDB CLI on ``path`` (read-only), as CSV cells."""
    proc = subprocess.run([str(duckdb_cli()), "-readonly", "-csv", "-noheader", str(path), "-c", sql],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return [line.split(",") for line in proc.stdout.splitlines()]


def packaged_views() -> set[str]:
    names = set()
    for entry in resources.files("warehouse.sql_views").iterdir():
        if entry.name.endswith(".sql"):
            names |= set(re.findall(r"CREATE OR REPLACE VIEW (\w+)", entry.read_text()))
    return names


def _read(path: Path) -> tuple[str, dict]:
    con = duckdb.connect(str(path), read_only=True)
    try:
        return storage_version(con), digest(con, con.execute("SELECT current_database()").fetchall()[0][0])
    finally:
        con.close()


def test_the_duckdb_cli_reads_every_view_of_a_rewritten_built_warehouse(old):
    path = old / "warehouse.duckdb"
    migrated = old / "migrated-in-place.duckdb"  # the rows a rewrite must keep: the fixture's, migrated as it stands
    shutil.copyfile(path, migrated)
    con = duckdb.connect(str(migrated))
    try:
        apply_migrations(con, migrations())
    finally:
        con.close()
    version, before = _read(migrated)
    assert version.startswith("v2.")  # the fixture is in duckdb 2.0's format, which the 1.x CLI refuses
    refused = subprocess.run([str(duckdb_cli()), "-readonly", str(path), "-c", "SELECT 1"], capture_output=True,
                             text=True, timeout=120)
    assert refused.returncode != 0 and "version number" in refused.stderr
    wh = Warehouse(old)  # the write open rewrites it
    version, after = _read(path)
    applied = {"schema_migrations"}  # the same migrations, applied at other times
    assert version == f"{STORAGE_VERSION}+" and after["schema_migrations"][0] == before["schema_migrations"][0]
    assert {t: d for t, d in after.items() if t not in applied} == {t: d for t, d in before.items() if t not in applied}
    assert not any(path.with_name(path.name + suffix).exists() for suffix in (BACKUP_SUFFIX, COPY_SUFFIX))
    metrics = [m for (m,) in wh.rows("SELECT DISTINCT metric FROM scores")]
    views = {name for (name,) in cli(path, "SELECT view_name FROM duckdb_views() WHERE NOT internal")}
    assert packaged_views() | {f"scores_wide_{m}" for m in metrics} <= views
    for view in sorted(views):
        (count,), = cli(path, f'SELECT count(*) FROM "{view}"')
        assert int(count) == wh.rows(f'SELECT count(*) FROM "{view}"')[0][0], view
    models = [c for (c,) in cli(path, "SELECT column_name FROM information_schema.columns WHERE table_name = "
                                       "'scores_wide_dcd'") if c not in WIDE_KEYS]
    assert models and all(int(cli(path, f'SELECT count("{m}") FROM scores_wide_dcd')[0][0]) ==
                          wh.rows(f'SELECT count("{m}") FROM scores_wide_dcd')[0][0] > 0 for m in models)


def test_a_new_warehouse_is_written_at_the_compatible_version(data_dir):
    wh = Warehouse(data_dir)
    wh.insert("datasets", [{"dataset": "d", "source": "builtin"}])
    assert _read(wh.path)[0] == f"{STORAGE_VERSION}+"
    assert cli(wh.path, "SELECT dataset, source FROM datasets") == [["d", "builtin"]]


REWRITE = """
import sys
from warehouse import Warehouse
print('opening', flush=True)
Warehouse(sys.argv[1])
print('done', flush=True)
"""


def test_a_rewrite_killed_at_any_point_leaves_the_warehouse_whole(tmp_path):
    """kill -9 of a process rewriting a duckdb-2.0-format warehouse, at several points: the file then holds every
    row at the old or the new storage version, and the next open finishes the job."""
    source = tmp_path / "source.duckdb"
    con = duckdb.connect(str(source))  # duckdb 2.0's default format, as scout wrote it before
    apply_migrations(con, migrations())
    con.execute("CREATE TABLE filler AS SELECT range AS i, md5(range::VARCHAR) AS s FROM range(500000)")
    con.close()
    _, expected = _read(source)
    outcomes = set()
    for delay in (0.2, 0.7, 1.4):
        data_dir = tmp_path / f"kill-{delay}"
        data_dir.mkdir()
        shutil.copy(source, data_dir / "warehouse.duckdb")
        proc = subprocess.Popen([sys.executable, "-c", REWRITE, str(data_dir)], cwd=REPO, stdout=subprocess.PIPE,
                                text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
        assert proc.stdout.readline().strip() == "opening"
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        version, found = _read(data_dir / "warehouse.duckdb")
        outcomes.add(version[:2])
        assert {k: v for k, v in found.items() if not k.startswith("view ")} == \
            {k: v for k, v in expected.items() if not k.startswith("view ")}, delay
        Warehouse(data_dir)  # the next open completes the rewrite and cleans up
        version, found = _read(data_dir / "warehouse.duckdb")
        assert version == f"{STORAGE_VERSION}+" and found["filler"] == expected["filler"]
        assert sorted(p.name for p in data_dir.iterdir()) == ["artifacts", "warehouse.duckdb"]
    assert "v2" in outcomes, outcomes  # at least one kill landed before the swap (the others may land after it)
