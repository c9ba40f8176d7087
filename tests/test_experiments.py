"""The appendix analyses end to end on small synthetic data, with known answers: decoupled regret flat in the
number of scanners, a no-effect sweep exactly flat, the t-tests equal scipy's; plus the cross-dataset split and
the --scanner option."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch
from scipy import stats

from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.policy import policy_seed, policy_summary
from scout.routing.evaluation.experiments.proxy_ablation import (
    proxy_ablation_counts, proxy_ablation_seed, proxy_ablation_tests,
)
from scout.routing.evaluation.experiments.scalability import scalability_seed, scalability_summary, scanner_counts
from scout.routing.evaluation.experiments.sweeps import PAPER_SWEEPS, sweep_seed, sweep_spec, sweep_summary
from scout.routing.evaluation.protocol import evaluate_seed, fit_on
from scout.routing.evaluation.scanner_option import ScannerOption, parse_scanner
from scout.routing.evaluation.splits import CrossDatasetSplit, make_split
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.registry import RouterSettings

torch.set_num_threads(1)

# Small networks that learn something from ~100 rows in a few steps.
FAST = {f"{r}.{k}": v for r in ("scout", "scout-nodc", "zooter")
        for k, v in (("epochs", 3), ("lr", 1e-2), ("T", 0.05), ("batch_size", 32))}
FAST["scout.cv_folds"] = 3


@pytest.fixture(scope="module")
def data() -> RoutingData:
    return synthetic_scores(n_objects=25, views=5, d=12, n_invariant=0, seed=3, elevation_effect=0.05)


@pytest.fixture(scope="module")
def fast() -> RouterSettings:
    return RouterSettings(metric="dcd", overrides=FAST)


def test_decoupled_regret_is_flat_in_the_number_of_scanners_and_coupled_regret_is_not(data, fast):
    rows = scalability_seed(data, 0, fast, routers=("scout", "scout-nodc", "zooter"), counts=(0, 2, 6),
                            scanner_scores="perfect")
    by = {(r["router"], r["subspace"], r["n_invariant"]): r for r in rows}
    for sub in ("c0", "c_dep"):  # the viewpoint-dependent models: unchanged by construction
        assert by[("scout", sub, 0)]["regret"] == by[("scout", sub, 2)]["regret"] == by[("scout", sub, 6)]["regret"]
    assert by[("scout-nodc", "c0", 0)]["regret"] != by[("scout-nodc", "c0", 6)]["regret"]  # retrained, changed
    assert by[("zooter", "c0", 6)]["regret"] == by[("scout-nodc", "c0", 6)]["regret"]  # the same network
    assert not any(r["router"] == "zooter" and r["subspace"] != "c0" for r in rows)  # rank-only: C0
    assert by[("scout", "c", 2)]["retrained"] is False and by[("scout-nodc", "c", 2)]["retrained"] is True
    assert ("scout", "c", 0) not in by  # C needs a scanner
    summary = {(s["router"], s["subspace"], s["n_invariant"]): s for s in scalability_summary(rows)}
    assert summary[("scout", "c0", 6)]["regret_mean"] == by[("scout", "c0", 6)]["regret"]
    assert scanner_counts(150) == (0, 10, 20, 50, 100, 150)
    with pytest.raises(InvalidInputError, match="keep K ≤ 100"):
        scalability_seed(data, 0, fast, routers=("scout",), counts=(0, 200), subspaces=("c",))


def test_a_sweep_over_a_setting_without_effect_is_exactly_flat(data, fast):
    # z-hat's ridge alpha cannot change a C0 choice; kNN's smoothing beta does nothing without categories
    no_tags = RoutingData(data.X, data.S, data.objects, None, data.kinds, data.names)
    rows = [r for seed in (0, 1) for r in sweep_seed(data, seed, fast, sweep_spec("scout", "alpha", ("1", 1e3, 1e6),
                                                                                 "c0"))]
    rows += [r for seed in (0, 1) for r in sweep_seed(no_tags, seed, fast, sweep_spec("knn", "beta", (0.2, 1.0)))]
    rows += [r for seed in (0, 1) for r in sweep_seed(data, seed, fast, sweep_spec("knn", "k", (1, "20")))]
    summary = sweep_summary(rows)
    curves: dict[tuple, list] = {}
    for s in summary:
        curves.setdefault((s["router"], s["param"]), []).append(s)
    for key in (("scout", "alpha"), ("knn", "beta")):
        assert len({(c["regret_mean"], c["regret_se"]) for c in curves[key]}) == 1, key
    assert curves[("knn", "k")][0]["regret_mean"] != curves[("knn", "k")][1]["regret_mean"]
    assert [c["value"] for c in curves[("knn", "k")]] == [1, 20]  # checked values, not the strings given
    assert [c["value"] for c in curves[("scout", "alpha")]] == [1.0, 1e3, 1e6]
    assert all(c["n_seeds"] == 2 and c["regret_se"] is not None for c in summary)
    assert PAPER_SWEEPS["scout.alpha"].subspace == "c" and sweep_spec("scout", "beta").values[4] == 0.7
    with pytest.raises(InvalidInputError, match="no paper sweep"):
        sweep_spec("scout", "dropout")
    with pytest.raises(InvalidInputError, match="out of range"):
        sweep_seed(data, 0, fast, sweep_spec("knn", "k", (0,)))


def _ablation_rows(regrets: dict[str, list[float]], metric: str = "m") -> list[dict]:
    return [{"metric": metric, "subspace": "c", "z_mode": mode, "seed": seed, "regret": value, "baseline_regret": 1.0}
            for mode, values in regrets.items() for seed, value in enumerate(values)]


def test_proxy_t_tests_are_scipy_paired_tests_both_ways_and_count_the_table_row():
    rng = np.random.default_rng(0)
    ours = rng.normal(1.0, 0.1, 12)
    rows = _ablation_rows({"weighted": ours.tolist(), "true": (ours + rng.normal(0.1, 0.05, 12)).tolist(),
                           "equal": ours.tolist(), "onehot": (ours - rng.normal(0.1, 0.05, 12)).tolist()})
    random.Random(0).shuffle(rows)  # pairing is by seed, not by row order
    tests = {t["alternative"]: t for t in proxy_ablation_tests(rows)}
    by = {(r["z_mode"], r["seed"]): r["regret"] for r in rows}
    for alt in ("true", "onehot"):
        a, b = [by[("weighted", s)] for s in range(12)], [by[(alt, s)] for s in range(12)]
        assert tests[alt]["p_improvement"] == stats.ttest_rel(a, b, alternative="less").pvalue
        assert tests[alt]["p_deterioration"] == stats.ttest_rel(a, b, alternative="greater").pvalue
    assert tests["true"]["improved"] and not tests["true"]["deteriorated"]
    assert tests["onehot"]["deteriorated"] and not tests["onehot"]["improved"]
    assert tests["equal"]["p_improvement"] is None and not tests["equal"]["improved"]  # identical samples
    (counts,) = [c for c in proxy_ablation_counts(tests.values()) if c["alternative"] == "true"]
    assert counts == {"subspace": "c", "alternative": "true", "metrics": 1, "improvements": 1, "deteriorations": 0}
    with pytest.raises(InvalidInputError, match="same seeds"):
        proxy_ablation_tests([r for r in rows if not (r["z_mode"] == "true" and r["seed"] == 3)])


def test_proxy_ablation_end_to_end_only_c_depends_on_z_hat(data, fast):
    rows = [r for seed in (0, 1, 2) for r in proxy_ablation_seed(data, seed, fast, subspaces=("c0", "c"))]
    assert {r["z_mode"] for r in rows} == {"weighted", "true", "equal", "onehot"} and len(rows) == 24
    c0 = {(r["seed"], r["z_mode"]): r["regret"] for r in rows if r["subspace"] == "c0"}
    for seed in (0, 1, 2):
        assert len({c0[(seed, m)] for m in ("weighted", "true", "equal", "onehot")}) == 1
    c = [r["regret"] for r in rows if r["subspace"] == "c" and r["seed"] == 0]
    assert len(set(c)) > 1  # z-hat matters on C
    tests = proxy_ablation_tests(rows)
    assert {(t["subspace"], t["alternative"]) for t in tests} == {(s, a) for s in ("c0", "c")
                                                                  for a in ("true", "equal", "onehot")}
    assert all(t["p_improvement"] is None for t in tests if t["subspace"] == "c0")
    assert all(t["n_seeds"] == 3 for t in tests)


def test_policy_counts_chosen_and_best_models_by_group(data, fast):
    rows = policy_seed(data, 0, fast, ("oracle", "mean", "zooter"))
    assert {(r["router"], r["subspace"]) for r in rows} == {("oracle", "c0"), ("oracle", "c"), ("mean", "c0"),
                                                            ("mean", "c"), ("zooter", "c0")}
    for r in rows:
        if r["router"] == "oracle":
            assert r["chosen"] == pytest.approx(r["best"])
    n_test = len(make_split("reference", data.objects, 0).test)
    for key in {(r["router"], r["subspace"], r["grouping"]) for r in rows}:
        members = [r for r in rows if (r["router"], r["subspace"], r["grouping"]) == key]
        assert sum(r["chosen"] for r in members) == pytest.approx(n_test)
        assert sum(r["best"] for r in members) == pytest.approx(n_test)
    assert {r["group"] for r in rows if r["grouping"] == "elevation_band"} == {"high", "low"}
    assert {r["model"] for r in rows if r["subspace"] == "c"} == {*data.names, "scanner"}
    summary = {(s["router"], s["subspace"], s["grouping"], s["group"], s["model"]): s for s in policy_summary(rows)}
    high = summary[("oracle", "c0", "elevation_band", "high", "model0")]
    assert high["best_share"] > summary[("oracle", "c0", "elevation_band", "low", "model0")]["best_share"]
    assert high["chosen_share"] == pytest.approx(high["chosen"] / high["rows"])


def test_cross_dataset_split_trains_on_some_datasets_and_tests_on_every_view_of_another(data):
    labels = np.array(["a" if int(o[3:]) < 10 else "b" if int(o[3:]) < 20 else "c" for o in data.objects])
    spec = CrossDatasetSplit(("a", "b"), "c")
    one, two = make_split(spec, data.objects, 0, labels), make_split(spec, data.objects, 1, labels)
    np.testing.assert_array_equal(one.test, np.flatnonzero(labels == "c"))
    np.testing.assert_array_equal(one.train_val, np.flatnonzero(labels != "c"))
    np.testing.assert_array_equal(one.test, two.test)  # the seed moves the training side only
    assert any(not np.array_equal(f1[1], f2[1]) for f1, f2 in zip(one.folds, two.folds))
    labelled = RoutingData(data.X, data.S, data.objects, data.categories, data.kinds, data.names, datasets=labels)
    result = evaluate_seed(**labelled.protocol_args(), router_factory=RouterSettings(), router_name="knn", seed=0,
                           split=spec, scanner="perfect", subspaces=("c0", "c"), families=())
    assert result.split == "cross:a,b->c" and np.array_equal(result.test_rows, np.flatnonzero(labels == "c"))
    with pytest.raises(InvalidInputError, match="also a training dataset"):
        CrossDatasetSplit(("a", "c"), "c")
    with pytest.raises(InvalidInputError, match=r"datasets \['z'\] have no rows"):
        make_split(CrossDatasetSplit(("a",), "z"), data.objects, 0, labels)
    with pytest.raises(InvalidInputError, match="needs each row's dataset"):
        make_split(spec, data.objects, 0)


def test_scanner_option_parses_and_measured_scores_are_the_oracle_view(fast):
    assert parse_scanner(None) == parse_scanner("none") == ScannerOption("none")
    assert parse_scanner("perfect").label == "perfect" and parse_scanner(0.05).label == "fixed:0.05"
    assert parse_scanner("fixed:0.1") == parse_scanner("0.1") == ScannerOption("fixed", 0.1)
    assert parse_scanner("Ridge").estimator == "ridge" and parse_scanner("measured").estimator is None
    with pytest.raises(InvalidInputError, match="unknown scanner option"):
        parse_scanner("laser")
    with pytest.raises(InvalidInputError, match="finite"):
        parse_scanner("inf")
    scanned = synthetic_scores(n_objects=20, views=4, d=12, n_invariant=1, seed=5)
    measured = fit_on(scanned, fast, "knn", 0, scanner="measured")
    np.testing.assert_array_equal(measured.u_hat[:, 4], measured.u_test[:, 4])
    ridge = fit_on(scanned, fast, "knn", 0, scanner="ridge")
    assert ridge.router.params["view_invariant"] == "ridge" and not np.array_equal(ridge.u_hat[:, 4],
                                                                                   ridge.u_test[:, 4])
    coupled = fit_on(scanned, fast, "scout-nodc", 0, scanner="measured")
    assert "changes decoupled routers only" in coupled.notes[0]
    result = evaluate_seed(**scanned.protocol_args(), router_factory=fast, router_name="knn", seed=0,
                           scanner="measured", subspaces=("c",), families=("latency",))
    assert result.scanner == "measured" and all(r["extras"]["scanner"] == "measured"
                                                for r in result.evaluation_rows())
    with pytest.raises(InvalidInputError, match="already has measured view-invariant columns"):
        fit_on(scanned, fast, "knn", 0, scanner="perfect")
    with pytest.raises(InvalidInputError, match="needs measured scanner scores"):
        fit_on(scanned.dependent_only(), fast, "knn", 0, scanner="knn")


def test_routing_data_reads_the_arrays_the_evaluate_flow_stores(data):
    arrays = {"X": data.X, "S": data.S, "objects": data.objects.astype(str), "categories": data.categories.astype(str),
              "kinds": np.asarray(data.kinds), "models": np.asarray(data.names), "higher_is_better": np.asarray(False),
              "elevations": data.elevations}
    back = RoutingData.from_arrays(arrays, metric="dcd")
    assert back.names == data.names and back.kinds == data.kinds and back.metric == "dcd"
    np.testing.assert_array_equal(back.elevations, data.elevations)
    with pytest.raises(InvalidInputError, match="lacks arrays"):
        RoutingData.from_arrays({"X": data.X})
    with pytest.raises(InvalidInputError, match="one per row"):
        RoutingData(data.X, data.S, data.objects[:-1], None, data.kinds, data.names)
