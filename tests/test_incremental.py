"""Incremental correctness (issue 17): on a tiny real built-in pipeline (2 objects, 1 view each, 2 cheap models, 2 cheap
metrics), bumping one model's version and one metric's version recomputes exactly their cells, counted, and
nothing else; the old versions' rows stay stored and queryable while the views show the current versions.

Reconstruct and score run on a Dask cluster whose workers are threads of this process (a real LocalCluster,
processes=False): the bumped model and metric are registered at run time here, and worker processes would not see
them (each model still runs in its own isolated process, which rebuilds the bumped model from its factory).
"""

from __future__ import annotations

import pytest
from distributed import LocalCluster

from flows.catalog import add_dataset
from flows.generate import generate_flow
from flows.reconstruct import reconstruct_flow
from flows.run import run_flow
from flows.score import score_flow
from incremental_plugins import BumpedChamferL2, bumped_superquadric
from scout.metrics.registry import get_metric, register_metric
from scout.reconstruct.registry import get_model, register_model, reload_registry, unregister_model
from warehouse import Warehouse
from warehouse.lookups import view_model_scores

MODELS, METRICS = ["superquadric", "support-extrude"], ["cd_l2", "cd_l1"]
OBJECTS = 2
TABLES = {"views": "view_id", "reconstructions": "recon_id", "registrations": "recon_id",
          "scores": "recon_id, metric, metric_version"}


def snapshot(wh: Warehouse) -> dict[str, set[tuple]]:
    """Every row of the tables a stage writes, hashable (lists as tuples)."""
    def freeze(row: tuple) -> tuple:
        return tuple(tuple(v) if isinstance(v, list) else v for v in row)
    return {t: {freeze(r) for r in wh.rows(f"SELECT * EXCLUDE (created_at) FROM {t} ORDER BY {k}")}
            for t, k in TABLES.items()}


@pytest.fixture
def bumped():
    old_metric = get_metric("cd_l2")
    unregister_model("superquadric")
    register_model(bumped_superquadric)
    register_metric(BumpedChamferL2(), replace=True)
    try:
        yield get_model("superquadric").spec.version, get_metric("cd_l2").version, old_metric.version
    finally:
        reload_registry()
        register_metric(old_metric, replace=True)


@pytest.fixture
def cluster():
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as local:
        yield local.scheduler_address


def build(data_dir, address: str) -> tuple[dict, dict]:
    recon = run_flow(reconstruct_flow, data_dir, dask_address=address, models=MODELS)
    score = run_flow(score_flow, data_dir, dask_address=address, metrics=METRICS)
    return recon, score


def test_bumping_one_model_and_one_metric_recomputes_exactly_their_cells(data_dir, prefect_server, cluster, request):
    wh = Warehouse(data_dir)
    add_dataset(wh, "builtin", objects=OBJECTS)
    run_flow(generate_flow, data_dir, workers=1, protocols=["custom:45@30"], lightings=["flash"], width=48,
             height=48)  # worker processes: rendering needs its own process (EGL)
    recon, score = build(data_dir, cluster)
    n = OBJECTS  # one view per object
    assert (recon["computed"], score["computed"]) == (2 * n, 2 * 2 * n)
    assert wh.rows("SELECT DISTINCT status FROM reconstructions") == [("ok",)]
    old_model = get_model("superquadric").spec.version
    before = snapshot(wh)

    new_model, new_metric, old_metric = request.getfixturevalue("bumped")
    recon, score = build(data_dir, cluster)
    after = snapshot(wh)
    added = {t: after[t] - before[t] for t in TABLES}
    assert all(before[t] <= after[t] for t in TABLES)  # nothing stored was changed or removed
    assert added["views"] == set()
    assert recon["computed"] == len(added["reconstructions"]) == n  # the bumped model's cells only
    assert {(r[3], r[4], r[5], r[6]) for r in added["reconstructions"]} == {("superquadric", new_model, "ok", None)}
    assert len(added["registrations"]) == n  # only the new reconstructions are registered; the rest are reused
    # new superquadric reconstructions x both metrics (cd_l2 at its new version), support-extrude's x new cd_l2
    assert score["computed"] == len(added["scores"]) == 2 * n + n
    assert {(r[1], r[2]) for r in added["scores"]} == {("cd_l2", new_metric), ("cd_l1", get_metric("cd_l1").version)}
    # old versions stay queryable; the views show the current ones
    assert wh.rows("SELECT count(*) FROM reconstructions WHERE model = 'superquadric' AND model_version = ?",
                   [old_model]) == [(n,)]
    assert wh.rows("SELECT count(*) FROM scores WHERE metric = 'cd_l2' AND metric_version = ?", [old_metric]) == \
        [(2 * n,)]
    assert wh.rows("SELECT model, metric, count(*) FROM score_long GROUP BY ALL ORDER BY ALL") == \
        [(m, k, n) for m in sorted(MODELS) for k in sorted(METRICS)]  # one current cell each
    new_values = {r[3] for r in added["scores"] if r[1] == "cd_l2" and r[0] in {x[0] for x in added["reconstructions"]}}
    assert {v for (v,) in wh.rows("SELECT superquadric FROM scores_wide_cd_l2")} == new_values
    [(protocol,)] = wh.rows("SELECT DISTINCT protocol FROM views")
    per_view = view_model_scores(wh, "cd_l1", "viewpoint_dependent", "builtin", protocol, "flash").to_pylist()
    # one cell per view and model: the bumped model's old-version rows, still stored, are not in it
    assert sorted(r["model"] for r in per_view) == sorted(MODELS * n)
    recon, score = build(data_dir, cluster)  # and a rerun computes nothing
    assert (recon["computed"], score["computed"]) == (0, 0)
