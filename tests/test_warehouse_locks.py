"""An outside reader (another process holding a read-only DuckDB connection, as the duckdb CLI or a notebook does)
makes a writer wait, and past the wait stage its finished rows durably instead of failing; a second scout run on the
same data directory waits for the first or stops naming it; a killed run's writer lock is taken over (issue 17)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from flows.catalog import add_dataset
from flows.generate import generate_flow
from flows.run import run_flow
from warehouse import Warehouse
from warehouse.errors import WarehouseLockedError
from warehouse.locks import WriterLock
from warehouse.staging import pending

REPO = Path(__file__).resolve().parents[1]
GENERATE = {"protocols": ["custom:30@0"], "lightings": ["flash"], "width": 40, "height": 40}

# Holds a read-only connection to argv[1] from the moment argv[2] exists (or at once) until stdin closes.
HOLDER = """
import os, sys, time, duckdb
path, after = sys.argv[1], sys.argv[2]
while after != '-' and not any(os.scandir(after) if os.path.isdir(after) else ()):
    time.sleep(0.05)
while True:
    try:
        con = duckdb.connect(path, read_only=True)
        break
    except duckdb.IOException:  # the writer holds it for a moment
        time.sleep(0.05)
print('holding', flush=True)
sys.stdin.read()
"""


def hold(path: Path, after: Path | None = None) -> subprocess.Popen:
    """A second process holding a read-only connection (from when ``after`` has an entry); close its stdin to end."""
    return subprocess.Popen([sys.executable, "-c", HOLDER, str(path), str(after) if after else "-"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def release(proc: subprocess.Popen) -> None:
    proc.stdin.close()
    proc.wait(timeout=30)


def view_rows(i: int) -> list[dict]:
    return [{"view_id": f"v{i}-{k}", "object_id": "o", "protocol": "p", "lighting": "flash", "renderer": "r"}
            for k in range(3)]


def test_a_writer_waits_for_an_outside_reader_then_stores(data_dir, monkeypatch, capfd):
    wh = Warehouse(data_dir)
    monkeypatch.setenv("SCOUT_LOCK_WAIT_S", "60")
    holder = hold(wh.path)
    assert holder.stdout.readline().strip() == "holding"
    threading.Timer(2.0, holder.stdin.close).start()  # the reader goes away 2 s into the insert's wait
    start = time.monotonic()
    assert wh.insert("views", view_rows(0)) == 3
    assert time.monotonic() - start > 1.5  # it waited (and did not fail) while the reader held the file
    holder.wait(timeout=30)
    err = capfd.readouterr().err
    assert f"is locked by PID {holder.pid}" in err and "waiting up to 60 s" in err
    assert wh.rows("SELECT count(*) FROM views") == [(3,)] and pending(data_dir) == []


def test_past_the_wait_rows_are_staged_then_stored_once_the_lock_frees(data_dir, monkeypatch, capfd):
    wh = Warehouse(data_dir)
    monkeypatch.setenv("SCOUT_LOCK_WAIT_S", "0.5")
    holder = hold(wh.path)
    assert holder.stdout.readline().strip() == "holding"
    try:
        assert wh.insert("views", view_rows(0)) == 3  # staged: reported as the rows it holds
        start = time.monotonic()
        assert wh.insert("views", view_rows(1)) == 3  # staging already: one try, no second wait
        assert time.monotonic() - start < 0.5
        assert len(pending(data_dir)) == 2
        err = capfd.readouterr().err
        assert f"PID {holder.pid}" in err and "staging finished rows" in err
        with pytest.raises(WarehouseLockedError, match=rf"PID {holder.pid}.*6 rows of finished work.*rerun"):
            wh.store_staged()
    finally:
        release(holder)
    assert wh.rows("SELECT count(*) FROM views") == [(0,)]
    Warehouse(data_dir)  # the next write open (a rerun) stores them first
    assert wh.rows("SELECT count(*) FROM views") == [(6,)] and pending(data_dir) == []


def test_a_generate_run_with_a_reader_holding_the_file_keeps_every_rendered_view(data_dir, prefect_server,
                                                                                monkeypatch):
    """The issue's case: a reader holds the warehouse while views render. The run stops saying who holds it,
    with the finished views staged; once the reader is gone a rerun stores them and renders nothing again."""
    add_dataset(Warehouse(data_dir), "builtin", objects=3)
    monkeypatch.setenv("SCOUT_LOCK_WAIT_S", "1")
    views_dir = data_dir / "artifacts" / "views"
    views_dir.mkdir(parents=True)
    holder = hold(data_dir / "warehouse.duckdb", after=views_dir)  # from the first rendered file on
    try:
        with pytest.raises(WarehouseLockedError, match=rf"PID {holder.pid}.*finished work could not be stored.*rerun"):
            run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    finally:
        release(holder)
    files = {p: p.stat().st_mtime_ns for p in views_dir.rglob("*.png")}
    assert len(files) == 3 * 2  # rgb + mask of each object's view
    summary = run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    assert summary["computed"] == 0 and summary["objects"] == 0  # staged rows were stored before planning
    assert Warehouse(data_dir, read_only=True).rows("SELECT count(*) FROM views") == [(3,)]
    assert {p: p.stat().st_mtime_ns for p in views_dir.rglob("*.png")} == files


def test_a_second_run_on_the_same_data_dir_stops_naming_the_first_or_waits_for_it(data_dir, prefect_server,
                                                                                monkeypatch):
    add_dataset(Warehouse(data_dir), "builtin", objects=2)
    first = subprocess.Popen([sys.executable, "-m", "cli", "--data-dir", str(data_dir), "generate",
                              "--protocol", GENERATE["protocols"][0], "--lighting", "flash", "--size", "40",
                              "--workers", "1"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env={**os.environ, "PYTHONPATH": str(REPO)})
    lock = WriterLock(data_dir)
    deadline = time.monotonic() + 120
    while lock.holder().get("pid") != first.pid:
        assert first.poll() is None and time.monotonic() < deadline, first.stdout.read()
        time.sleep(0.1)
    monkeypatch.setenv("SCOUT_LOCK_WAIT_S", "0.5")
    with pytest.raises(WarehouseLockedError, match=rf"another scout run writes it.*PID {first.pid}.*generate"):
        run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    monkeypatch.setenv("SCOUT_LOCK_WAIT_S", "300")
    second = run_flow(generate_flow, data_dir, workers=1, **GENERATE)  # waits for the first to finish
    out, _ = first.communicate(timeout=300)
    assert first.returncode == 0, out
    assert second["computed"] == 0  # nothing rendered twice
    assert Warehouse(data_dir, read_only=True).rows("SELECT count(*) FROM views") == [(2,)]


def test_the_writer_lock_of_a_killed_run_is_taken_over(data_dir, capfd):
    code = ("import sys, time; from warehouse.locks import WriterLock\n"
            f"with WriterLock({str(data_dir)!r}):\n    print('locked', flush=True); time.sleep(600)")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.stdout.readline().strip() == "locked"
    with pytest.raises(WarehouseLockedError, match=rf"PID {proc.pid}"):
        with WriterLock(data_dir, wait_s=0.2):
            pass
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    with WriterLock(data_dir, wait_s=0):
        assert WriterLock(data_dir).holder()["pid"] == os.getpid()
        with WriterLock(data_dir, wait_s=0):  # re-entrant within the process
            pass
    assert f"taking over the writer lock of scout run PID {proc.pid}" in capfd.readouterr().err
    assert WriterLock(data_dir).holder() == {}  # released cleanly
