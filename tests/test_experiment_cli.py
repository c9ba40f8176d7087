"""`scout experiment ...` end to end through the CLI on imported synthetic-shaped .npz data (12 objects, 72 views,
2 seeds, tiny networks): real flows on a real Dask cluster, rows in migration 0008's tables, Markdown and PNG
results, the report's Experiments section; a rerun computes nothing and starts no cluster; a bad option is one
line before anything starts. `scout evaluate --train-datasets A --test-dataset B` measures every view of B."""

from __future__ import annotations

import numpy as np
import pytest

from scout.routing.evaluation.synthetic import synthetic_scores
from warehouse import Warehouse
from warehouse.npz.io import import_npz

SUFFIXES = ("_flash2", "_surround2", "_realistic")
FAST = ["--set", "scout.epochs=2", "--set", "scout.cv_folds=3", "--set", "scout.batch_size=32",
        "--set", "scout-nodc.epochs=2", "--set", "zooter.epochs=2"]
COMMON = ["--dataset", "dsa", "--seeds", "0-1", "--workers", "1", *FAST]
VIEWS = 72


def write_release_npz(path, seed: int, prefix: str) -> tuple:
    """A released-format .npz (4 models, lighting-suffixed names, elevations in the metadata) from the synthetic
    generator, and its categories CSV."""
    d = synthetic_scores(n_objects=12, views=6, d=8, n_invariant=0, seed=seed, elevation_effect=0.05)
    obj = np.repeat(np.arange(12), 6)
    names = [f"{o:03d}_{prefix}{SUFFIXES[i % 3]}" for i, o in enumerate(obj)]
    meta = np.array([[n, str(int(e)), "0"] for n, e in zip(names, d.elevations)])
    np.savez(path, y_all=d.S, all_embeddings=d.X.astype(np.float32), all_metadata=meta)
    cats = path.with_suffix(".csv")
    cats.write_text("Model Name,Category\n" + "".join(f"{o:03d}_{prefix},{'Can' if o % 2 else 'Box'}\n"
                                                      for o in range(12)))
    return path, cats


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """Two imported datasets; dsb's embeddings are also stored under dsa's extractor, as two release files of one
    embedding model would share it, so a cross-dataset run has common features."""
    root = tmp_path_factory.mktemp("experiments")
    wh = Warehouse(root / "data")
    for name, seed, prefix in (("dsa", 3, "obj"), ("dsb", 4, "thing")):
        npz, categories = write_release_npz(root / f"{name}.npz", seed, prefix)
        imported = import_npz(wh, npz, name, "dcd", categories)
        a = imported if name == "dsa" else a
    shared = [{"view_id": v, "extractor": a["extractor"], "extractor_version": a["extractor_version"], "dim": n,
               "vector": list(vec)}
              for v, n, vec in wh.rows("SELECT f.view_id, f.dim, f.vector FROM features f JOIN views USING (view_id)"
                                       " JOIN objects o USING (object_id) WHERE o.dataset = 'dsb'")]
    wh.insert("features", shared)
    return root / "data"


@pytest.fixture(scope="module", autouse=True)
def warm_cluster(warm_services):
    """Every command of this module on one warm cluster ($SCOUT_DASK_ADDRESS; each would start a LocalCluster)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SCOUT_DASK_ADDRESS", warm_services["SCOUT_DASK_ADDRESS"])
        yield


def scout_ok(scout_cli, data_dir, *args: str) -> str:
    code, out, err = scout_cli("--data-dir", str(data_dir), *args)
    assert code == 0, out + err
    return out


def count(data_dir, table: str) -> int:
    return Warehouse(data_dir, read_only=True).rows(f"SELECT count(*) FROM {table}")[0][0]


def rerun_computes_nothing(scout_cli, data_dir, table: str, *args: str) -> None:
    """The same command again: every seed is stored, so no flow starts and no row is added."""
    before = count(data_dir, table)
    out = scout_ok(scout_cli, data_dir, *args)
    assert "up to date" in out and "rows added" not in out, out
    assert count(data_dir, table) == before


def results(data_dir, analysis: str, name: str) -> str:
    path = data_dir / "results" / "experiments" / analysis / f"{name}.md"
    assert path.is_file(), sorted(p.name for p in path.parent.glob("*"))
    text = path.read_text()
    for image in [line.split("](")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")]:
        assert (path.parent / image).stat().st_size > 1000, image  # every figure it links was drawn
    return text


def test_proxy_ablation_stores_every_mode_per_seed_and_writes_the_t_tests(scout_cli, prefect_server, data_dir):
    args = ("experiment", "proxy-ablation", *COMMON)
    out = scout_ok(scout_cli, data_dir, *args)
    assert "experiment proxy_ablation (2 seeds): 8 rows added, 0 failed" in out
    rows = Warehouse(data_dir, read_only=True).rows("SELECT seed, z_mode, subspace FROM experiment_proxy_ablation")
    assert sorted(rows) == sorted((s, m, "c") for s in (0, 1) for m in ("weighted", "true", "equal", "onehot"))
    text = results(data_dir, "proxy-ablation", "dsa")
    assert "| dcd | C | equal | 2 |" in text and "| C | onehot | 1 |" in text and "scout.batch_size=32" in text
    rerun_computes_nothing(scout_cli, data_dir, "experiment_proxy_ablation", *args)


def test_scalability_keeps_the_decoupled_regret_flat_and_retrains_the_coupled_ones(scout_cli, prefect_server,
                                                                                   data_dir):
    args = ("experiment", "scalability", "--max-scanners", "2", *COMMON)
    scout_ok(scout_cli, data_dir, *args)
    rows = Warehouse(data_dir, read_only=True).rows(
        "SELECT seed, router, n_invariant, subspace, regret, retrained FROM experiment_scalability")
    assert len(rows) == 2 * (5 + 5 + 2)  # per seed: scout and scout-nodc on C0, C_dep (K = 0, 2) and C (K = 2)
    by = {(s, r, k, sub): (regret, retrained) for s, r, k, sub, regret, retrained in rows}
    for seed in (0, 1):
        for sub in ("c0", "c_dep"):  # by construction: the scanners never enter a decoupled router's learned part
            assert by[(seed, "scout", 0, sub)][0] == by[(seed, "scout", 2, sub)][0]
        assert by[(seed, "scout", 2, "c")][1] is False and by[(seed, "scout-nodc", 2, "c")][1] is True
    assert {r for _, r, *_ in rows} == {"scout", "scout-nodc", "zooter"}
    text = results(data_dir, "scalability", "dsa_dcd")
    assert "| C₀ | scout | 2 | no | 2 |" in text and "dsa_dcd_regret.png" in text
    rerun_computes_nothing(scout_cli, data_dir, "experiment_scalability", *args)


def test_a_sweep_stores_each_checked_value_and_draws_its_curve(scout_cli, prefect_server, data_dir):
    args = ("experiment", "sweep", "--router", "knn", "--param", "k", "--values", "1,5", *COMMON)
    scout_ok(scout_cli, data_dir, *args)
    rows = Warehouse(data_dir, read_only=True).rows("SELECT seed, value_index, value, router, param, subspace"
                                                    " FROM experiment_sweeps ORDER BY ALL")
    assert rows == [(s, i, v, "knn", "k", "c0") for s in (0, 1) for i, v in ((0, "1"), (1, "5"))]
    text = results(data_dir, "sweep", "dsa_dcd_knn.k")
    assert "**knn.k on C₀**" in text and "| 1 | 2 |" in text and "| 5 | 2 |" in text
    rerun_computes_nothing(scout_cli, data_dir, "experiment_sweeps", *args)


def test_policy_counts_add_up_to_the_test_views_per_router_and_subspace(scout_cli, prefect_server, data_dir):
    args = ("experiment", "policy", *COMMON)
    scout_ok(scout_cli, data_dir, *args)
    wh = Warehouse(data_dir, read_only=True)
    totals = wh.rows("SELECT router, subspace, grouping, seed, sum(chosen), sum(best), sum(n_rows) / count(DISTINCT"
                     " model) FROM experiment_policy GROUP BY ALL")
    assert {(r, sub) for r, sub, *_ in totals} == {(r, sub) for r in ("scout", "scout-nodc", "knn", "lr")
                                                   for sub in ("c0", "c")}
    for *_, chosen, best, n in totals:  # every grouping partitions the test views; C counts are grid-expected
        assert chosen == pytest.approx(n) and best == pytest.approx(n)
    text = results(data_dir, "policy", "dsa_dcd")
    assert "**scout on C₀: chosen vs truly best**" in text and "| elevation_band | unknown |" in text  # no angles
    rerun_computes_nothing(scout_cli, data_dir, "experiment_policy", *args)


def test_all_runs_only_what_is_missing_and_rebuilds_the_report(scout_cli, prefect_server, data_dir):
    out = scout_ok(scout_cli, data_dir, "experiment", "all", "--max-scanners", "2", "--sweeps", "lr.alpha", *COMMON)
    for analysis in ("proxy_ablation", "scalability", "policy"):  # the same runs as the commands above
        assert f"experiment {analysis}: up to date" in out, out
    assert "experiment sweep (2 seeds): 10 rows added" in out  # lr.alpha's five paper values
    page = (data_dir / "report" / "index.html").read_text()
    assert 'id="experiments"' in page and "sweep: dsa_dcd_lr.alpha" in page and "table-experiment-" in page
    for image in ("experiment_1_regret.png", "experiment_2_curve.png"):
        assert (data_dir / "report" / "figures" / image).is_file()


def test_cross_dataset_runs_train_on_one_dataset_and_measure_every_view_of_another(scout_cli, prefect_server,
                                                                                    data_dir):
    cross = ("--train-datasets", "dsa", "--test-dataset", "dsb", "--extractor", "imported:dsa", "--seeds", "0-1",
             "--workers", "1")
    scout_ok(scout_cli, data_dir, "experiment", "policy", "--routers", "knn", "--subspaces", "c0", *cross)
    wh = Warehouse(data_dir, read_only=True)
    assert wh.rows("SELECT DISTINCT dataset FROM experiment_runs WHERE analysis = 'policy' AND dataset LIKE"
                   " 'cross%'") == [("cross:dsa->dsb",)]
    assert wh.rows("SELECT DISTINCT n_rows FROM experiment_policy WHERE grouping = 'all' AND run_id IN (SELECT run_id"
                   " FROM experiment_runs WHERE dataset = 'cross:dsa->dsb')") == [(VIEWS,)]
    assert "measured on every view of dsb" in results(data_dir, "policy", "cross_dsa-_dsb_dcd")
    scout_ok(scout_cli, data_dir, "evaluate", "--routers", "mean,knn", "--families", "none", "--format", "csv",
             *cross)
    per_seed = wh.rows("SELECT router, seed, count(*) FROM evaluation_choices c JOIN evaluation_runs r USING"
                       " (run_id) WHERE r.dataset = 'cross:dsa->dsb' GROUP BY ALL")
    assert sorted(per_seed) == [(r, s, VIEWS) for r in ("knn", "mean") for s in (0, 1)]
    from report import build_report

    page = build_report(data_dir, data_dir / "cross-report").read_text()
    assert "cross-dataset: trained on dsa (the seeds split these only), measured on every view of dsb" in page


@pytest.mark.parametrize("args, needles", [
    (("experiment", "policy", "--set", "scout.nope=1"), ("unknown setting 'scout.nope'",)),
    (("experiment", "proxy-ablation", "--profile", "paper-nope"), ("paper-nope",)),
    (("experiment", "policy", "--scanner", "bogus"), ("unknown scanner option 'bogus'",)),
    (("experiment", "policy", "--train-datasets", "dsa"), ("--test-dataset",)),
    (("experiment", "policy", "--dataset", "dsa", "--scanner", "measured"), ("needs measured scanner scores",)),
    (("experiment", "policy", "--dataset", "nope"), ("unknown dataset 'nope'",)),
    (("experiment", "policy", "--routers", "scout,nope"), ("unknown router 'nope'",)),
    (("experiment", "sweep", "--router", "knn", "--param", "nope", "--values", "1"), ("knn.nope",)),
    (("experiment", "scalability", "--max-scanners", "-1"), ("--max-scanners",)),
    (("experiment", "all", "--sweeps", "scout.nope"), ("--sweeps", "scout.nope")),
    (("evaluate", "--train-datasets", "dsa", "--test-dataset", "dsa"), ("also a training dataset",)),
])
def test_a_bad_option_is_one_line_before_anything_starts(scout_cli, data_dir, args, needles):
    code, _, err = scout_cli("--data-dir", str(data_dir), *args)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]
