"""A warehouse built before issue 13's layout (main at 04a349f: tests/data/build_old_warehouse.py) opens with
this code at its schema version, every stored row fits its row model, the planners find nothing missing for
what it holds, and its stopped evaluation run resumes where it stopped."""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path

import duckdb
import pytest

from flows.evaluate import evaluate_flow
from flows.features import plan_features
from flows.generate import plan_generate, renderer_config
from flows.reconstruct import plan_reconstruct, select_models
from flows.run import run_flow
from flows.score import plan_score, select_metrics
from flows.train import train_flow
from schemas.rows import ROW_MODELS
from scout.features.registry import get_extractor
from warehouse import Warehouse
from warehouse.connect import migrations
from warehouse.validate import validate_rows

FIXTURE = Path(__file__).parent / "data" / "old_warehouse.duckdb.gz"
EVALUATION = {"metric": "dcd", "dataset": "released", "routers": ["mean", "lr", "oracle"], "seeds": [50, 51],
              "extractor": "imported:released"}


@pytest.fixture
def old(tmp_path) -> Path:
    data_dir = tmp_path / "old"
    data_dir.mkdir()
    with gzip.open(FIXTURE) as src, open(data_dir / "warehouse.duckdb", "wb") as dst:
        shutil.copyfileobj(src, dst)
    return data_dir


def test_old_warehouse_opens_at_the_current_schema_and_its_rows_fit_the_models(old):
    con = duckdb.connect(str(old / "warehouse.duckdb"), read_only=True)
    try:  # the tables it was built with (tables of later migrations start empty)
        built = {name for (name,) in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    finally:
        con.close()
    wh = Warehouse(old)
    assert wh.schema_version() == max(n for n, _, _ in migrations())  # built at version 6, migrated forward
    for table in ROW_MODELS:
        rows = wh.query(f"SELECT * FROM {table}").to_pylist()
        assert rows or table not in built, f"the fixture holds no {table} rows"
        assert len(validate_rows(table, rows)) == len(rows)


def test_old_warehouse_plans_only_what_changed_since(old):
    wh = Warehouse(old)
    stored = set(wh.rows("SELECT model, model_version FROM models"))
    specs = select_models(["superquadric", "support-extrude"])
    planned = {(c["model"], c["model_version"]) for c in plan_reconstruct(wh, specs, "builtin")}
    assert planned == {(s.name, s.version) for s in specs} - stored  # empty unless a model's version moved on
    renderers = {r for (r,) in wh.rows("SELECT DISTINCT renderer FROM views WHERE object_id IN"
                                       " (SELECT object_id FROM objects WHERE dataset = 'builtin')")}
    views = plan_generate(wh, "builtin", ["custom:45@30"], ["flash"], 32, 32)
    assert (views == []) == (renderer_config(32, 32, 40.0) in renderers)
    metrics = set(wh.rows("SELECT metric, metric_version FROM metrics"))
    cd_l2 = select_metrics(["cd_l2"])
    assert (plan_score(wh, cd_l2, "builtin") == {}) == ((cd_l2[0].name, cd_l2[0].version) in metrics)
    ext = get_extractor("handcrafted")
    has_features = bool(wh.rows("SELECT 1 FROM features WHERE extractor = ? AND extractor_version = ?",
                                [ext.name, ext.version]))
    assert (plan_features(wh, "handcrafted", "builtin") == []) == has_features
    (n_views,) = wh.rows("SELECT count(*) FROM views JOIN objects USING (object_id) WHERE dataset = 'builtin'")[0]
    lathe = plan_reconstruct(wh, select_models(["lathe"]), "builtin")  # a model it never ran: one cell per view
    assert len(lathe) == n_views == 4 and {c["model"] for c in lathe} == {"lathe"}
    dcd = plan_score(wh, select_metrics(["dcd"]), "builtin")  # a metric it never scored: every reconstruction
    assert sum(len(cells) for cells in dcd.values()) == 2 * n_views


def test_old_warehouse_resumes_its_stopped_evaluation_and_retrains_in_place(old, prefect_server):
    wh = Warehouse(old)
    before = wh.rows("SELECT * FROM evaluations ORDER BY ALL")
    (old_run,) = wh.rows("SELECT run_id FROM evaluation_runs")
    assert {s for (s,) in wh.rows("SELECT DISTINCT seed FROM evaluations")} == {50}
    summary = run_flow(evaluate_flow, old, workers=1, **EVALUATION)
    assert summary["run_id"] == old_run[0] and not summary["failures"]
    assert summary["computed"] == len(before)  # seed 51's evaluations rows, as many as seed 50 has
    after = wh.rows("SELECT * FROM evaluations ORDER BY ALL")
    assert [r for r in after if r[4] == 50] == before  # seed 50 is kept, not recomputed
    assert {(r[3], r[4]) for r in after} == {(router, seed) for router in EVALUATION["routers"] for seed in (50, 51)}
    assert wh.rows("SELECT count(*) FROM evaluation_choices WHERE seed = 51")[0][0] > 0
    assert run_flow(evaluate_flow, old, workers=1, **EVALUATION)["computed"] == 0
    (old_router,) = wh.rows("SELECT run_id FROM router_runs")
    trained = run_flow(train_flow, old, workers=1, metric="dcd", router="lr", dataset="released",
                       extractor="imported:released")
    assert trained["run_id"] == old_router[0] and trained["computed"] == 1  # its artifact was not copied along
    assert Path(trained["artifact"], "router.json").is_file()
    assert wh.rows("SELECT count(*), min(artifact_uri) FROM router_runs") == [(1, Path(trained["artifact"]).as_uri())]
