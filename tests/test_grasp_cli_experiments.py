"""`scout experiment grasp` and `scout experiment pick` end to end on a tiny real warehouse (3 built-in objects,
1 view each, 2 models, one warm Dask worker shared by every command; SCOUT with 2 CV folds so that 2 training objects suffice): scores, choices, picks, tables and
figures stored, the numbers the tables print are the stored ones, a rerun computes nothing, bad input is one line."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]
OBJECTS = "bottle_02,can_00,box_01"  # the first three built-in objects (seed 0)
BUILD = ["pipeline", "--source", "builtin", "--objects", "3", "--protocol", "custom:45@30", "--lighting",
         "flash", "--size", "48", "--models", "superquadric,support-extrude", "--metrics", "cd_l2",
         "--stages", "catalog,generate,reconstruct,score,features"]
ROUTING = ["--metric", "cd_l2", "--set", "scout.cv_folds=2"]


@pytest.fixture(scope="module")
def cluster(prefect_server):
    """One warm worker for every command of this module (a LocalCluster per command costs ~20 s under load)."""
    from distributed import LocalCluster

    from flows.environment import local_cluster_kwargs

    with LocalCluster(**local_cluster_kwargs(1)) as shared:
        yield shared.scheduler_address


@pytest.fixture(scope="module")
def scout(cluster):
    def run(data_dir: Path, *argv: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *argv, "--dask-address",
                               cluster], cwd=REPO, capture_output=True, text=True, timeout=900)
    return run


@pytest.fixture(scope="module")
def built(tmp_path_factory, scout):
    data_dir = tmp_path_factory.mktemp("grasp-exp")
    done = scout(data_dir, *BUILD)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return data_dir


@pytest.fixture(scope="module")
def grasp_run(built, scout):
    first = scout(built, "experiment", "grasp", "--objects", OBJECTS, *ROUTING)
    again = scout(built, "experiment", "grasp", "--objects", OBJECTS, *ROUTING)
    return built, first, again


def count(wh: Warehouse, sql: str, params: list | None = None) -> int:
    return wh.rows(sql, params)[0][0]


def test_experiment_grasp_stores_rows_table_and_figures(grasp_run):
    data_dir, first, _ = grasp_run
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    wh = Warehouse(data_dir, read_only=True)
    assert count(wh, "SELECT count(*) FROM scores WHERE metric IN ('grasp_collision', 'grasp_success', 'iou')") == 18
    assert count(wh, "SELECT count(*) FROM grasp_choices") == 6  # 3 views (one per object) x 2 settings
    assert {r[0] for r in wh.rows("SELECT DISTINCT setting FROM grasp_choices")} == {"novel_view", "novel_object"}
    assert count(wh, "SELECT count(*) FROM grasp_choices WHERE chosen NOT IN ('superquadric', 'support-extrude')") == 0
    (experiment_id, params), = wh.rows("SELECT experiment_id, params FROM grasp_experiments WHERE kind = 'grasp'")
    params = json.loads(params)
    assert sorted(params["objects"]) == sorted(OBJECTS.split(",")) and len(params["view_ids"]) == 3
    table = (data_dir / "results" / "grasp" / "table5.md").read_text()
    assert "| object | superquadric | support-extrude | SCOUT (novel obj.) | SCOUT (novel view) |" in table
    figures = sorted((data_dir / "results" / "grasp" / "figures").glob(f"*-{experiment_id[-8:]}.png"))
    assert len(figures) == 3 and all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in figures)


def test_table5_prints_the_stored_scores(grasp_run):
    data_dir = grasp_run[0]
    wh = Warehouse(data_dir, read_only=True)
    params = json.loads(wh.rows("SELECT params FROM grasp_experiments WHERE kind = 'grasp'")[0][0])
    stored = dict(((o, m, k), v) for o, m, k, v in wh.rows(
        "SELECT object_name, model, metric, value FROM score_long WHERE list_contains(?, view_id)",
        [params["view_ids"]]))
    table = (data_dir / "results" / "grasp" / "table5.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| can_00 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    for model, cell in zip(("superquadric", "support-extrude"), cells[1:3]):
        collision, iou = (float(x) for x in cell.split(" / "))
        assert collision == pytest.approx(stored[("can_00", model, "grasp_collision")], abs=5e-5)
        assert iou == pytest.approx(stored[("can_00", model, "iou")], abs=5e-5)
    assert cells[3] in ("superquadric", "support-extrude") and cells[4] in ("superquadric", "support-extrude")


def test_experiment_grasp_rerun_computes_nothing(grasp_run):
    _, first, again = grasp_run
    assert again.returncode == 0, again.stderr[-3000:]
    assert re.search(r"experiment grasp: 0 rows added, 0 failed", again.stdout), again.stdout
    assert "grasp-score" not in again.stderr and "grasp-route" not in again.stderr


def test_experiment_pick_on_one_object_then_rerun(grasp_run, scout):
    data_dir = grasp_run[0]
    argv = ["experiment", "pick", "--objects", "box_01", "--attempts", "2", "--proposals", "30", *ROUTING]
    first = scout(data_dir, *argv)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    wh = Warehouse(data_dir, read_only=True)
    rows = wh.rows("SELECT attempts, successes, executed, failed, len(rises) FROM grasp_picks")
    assert len(rows) == 2  # one view x two models
    assert all(a == 2 and 0 <= s <= e <= 2 and not f and n == e for a, s, e, f, n in rows)
    table = (data_dir / "results" / "grasp" / "table7.md").read_text()
    assert "| model | box_01 | mean rate |" in table and "| SCOUT (novel obj.) |" in table
    again = scout(data_dir, *argv)
    assert again.returncode == 0 and "experiment pick: 0 rows added, 0 failed" in again.stdout, again.stderr[-2000:]
    assert count(Warehouse(data_dir, read_only=True), "SELECT count(*) FROM grasp_picks") == 2


@pytest.mark.parametrize("argv, message", [
    (("--objects", "nope"), "objects ['nope'] are not valid objects of the warehouse"),
    (("--objects", OBJECTS, "--models", "nope"), "unknown models ['nope']"),
    (("--objects", OBJECTS, "--set", "scout.nope=1"), "nope"),
])
def test_bad_experiment_input_is_one_line(built, scout_cli, argv, message):
    code, out, err = scout_cli("--data-dir", str(built), "experiment", "grasp", *argv)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_the_report_shows_both_tables_and_the_figures(grasp_run):
    from report.build import build_report

    data_dir = grasp_run[0]
    page = build_report(data_dir).read_text()
    assert 'id="grasp-table5"' in page and "SCOUT (novel view)" in page
    shown = [name for name in (data_dir / "report" / "figures").iterdir() if name.name.startswith("grasp-")]
    assert len(shown) == 3 and all(f'src="figures/{f.name}"' in page for f in shown)
