"""`scout benchmark-data` builds in steps: a smaller composition (--builtin-objects, --ycb-limit) and a subset of
stages run now, and the same command with a larger composition later adds only what is new."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]


def _scout(data: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data), *args], cwd=REPO,
                          capture_output=True, text=True, timeout=600)


def _objects(data: Path) -> dict[str, int]:
    return dict(Warehouse(data, read_only=True).rows("SELECT dataset, count(*) FROM objects GROUP BY 1"))


def test_benchmark_data_grows_from_a_small_composition(tmp_path):
    data = tmp_path / "data"
    run = _scout(data, "benchmark-data", "--builtin-objects", "2", "--ycb-limit", "1", "--stages", "catalog")
    assert run.returncode == 0, run.stderr
    assert _objects(data) == {"builtin": 2, "ycb-pip": 1}
    assert "Failed to create the Prefect home" not in run.stderr  # a fresh data directory warns of nothing
    run = _scout(data, "benchmark-data", "--builtin-objects", "3", "--ycb-limit", "2", "--stages", "catalog")
    assert run.returncode == 0, run.stderr
    assert _objects(data) == {"builtin": 3, "ycb-pip": 2}


def test_benchmark_data_refuses_an_unknown_stage_before_anything_runs(tmp_path):
    data = tmp_path / "data"
    run = _scout(data, "benchmark-data", "--stages", "catalog,scoring")
    assert run.returncode == 2
    assert "unknown stages ['scoring']" in run.stderr
    assert not (data / "warehouse.duckdb").exists()
