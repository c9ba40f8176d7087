"""Grid-averaged regret (closed form) against brute-force enumeration, the reference grids, evaluate_seed."""

import itertools

import numpy as np
import pytest

from scout.errors import InvalidInputError
from scout.routing.base import to_utility
from scout.routing.evaluation.grids import CostGrid, build_grid, grid_c, grid_c0, grid_c_dep
from scout.routing.evaluation.protocol import evaluate_seed
from scout.routing.evaluation import regret as regret_module
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.scalability import invariant_scores, scalability_seed, scalability_summary
from scout.routing.evaluation.experiments.sweeps import SweepSpec, sweep_seed
from scout.routing.evaluation.regret import grid_choice_shares, grid_regret, regret_at_cost

DEP, INV = "viewpoint_dependent", "view_invariant"
KINDS5 = [DEP] * 4 + [INV]


def brute_force(u, u_hat, grid):
    """Enumerate every cost vector of the grid (the reference's itertools.product loop, vectorised)."""
    cols = list(grid.columns)
    costs = np.array(list(itertools.product(*grid.values)))  # N × len(cols)
    net = u[None, :, cols] - costs[:, None, :]
    pick = np.argmax(u_hat[None, :, cols] - costs[:, None, :], axis=2)
    best = net.max(axis=2)
    chosen = np.take_along_axis(net, pick[..., None], axis=2)[..., 0]
    router = (best - chosen).mean(axis=1).mean()
    per_model = (best[..., None] - net).mean(axis=1).mean(axis=0)
    return router, per_model


@pytest.mark.parametrize("seed", range(6))
def test_random_small_grid_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(50, 4))
    u_hat = u + rng.normal(scale=0.7, size=u.shape)
    grid = CostGrid("t", (0, 1, 2, 3), tuple(np.sort(rng.normal(size=5)) for _ in range(4)))
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    np.testing.assert_allclose(got.per_model, per_model, rtol=0, atol=1e-12)


def test_uneven_grid_sizes_and_column_subset():
    rng = np.random.default_rng(7)
    u, u_hat = rng.normal(size=(30, 5)), rng.normal(size=(30, 5))
    grid = CostGrid("t", (0, 2, 4), (rng.normal(size=3), rng.normal(size=7), rng.normal(size=2)))
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    np.testing.assert_allclose(got.per_model, per_model, atol=1e-12)


def test_ties_follow_numpy_first_index():
    rng = np.random.default_rng(3)
    u = rng.integers(-3, 1, size=(200, 4)).astype(float)
    u_hat = rng.integers(-3, 1, size=(200, 4)).astype(float)
    grid = CostGrid("t", (0, 1, 2, 3), tuple(np.arange(-1.0, 3.0) for _ in range(4)))
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    np.testing.assert_allclose(got.per_model, per_model, atol=1e-12)
    assert got.router > 0  # ties do occur and are resolved, not skipped


def test_infinite_costs():
    rng = np.random.default_rng(4)
    u = rng.integers(-3, 1, size=(100, 4)).astype(float)
    u_hat = u + rng.integers(-1, 2, size=u.shape)
    inf_grid = np.array([0.0, 1.0, np.inf])
    grid = CostGrid("t", (0, 1, 2, 3), (inf_grid, inf_grid, inf_grid, np.array([0.0, 2.0])))
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert np.isfinite(got.router) and got.router == pytest.approx(router, abs=1e-12)
    assert np.array_equal(np.isinf(got.per_model), [True, True, True, False])
    assert got.per_model[3] == pytest.approx(per_model[3], abs=1e-12)


def test_ruled_out_predictions_minus_inf():
    rng = np.random.default_rng(6)
    u = rng.normal(size=(60, 4))
    u_hat = rng.normal(size=(60, 4))
    u_hat[rng.random(u_hat.shape) < 0.3] = -np.inf
    u_hat[0] = -np.inf  # every model ruled out: numpy's argmax takes the first
    inf_grid = np.array([0.0, 0.5, np.inf])
    grid = CostGrid("t", (0, 1, 2, 3), (inf_grid, rng.normal(size=4), inf_grid, rng.normal(size=3)))
    got = grid_regret(u, u_hat, grid)
    router, _ = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    with pytest.raises(InvalidInputError, match="NaN or inf"):
        grid_regret(u, np.where(u_hat == -np.inf, np.inf, u_hat), grid)


def test_regret_at_cost_hand_computed():
    u = np.array([[1.0, 2.0, 0.5], [3.0, 1.0, 2.0]])
    u_hat = np.array([[2.0, 1.0, 0.0], [1.5, 1.0, 0.0]])  # row 2: û − c ties columns 0 and 1 → column 0
    costs = np.array([0.5, 0.0, np.inf])
    # net u − c: [[0.5, 2, −inf], [2.5, 1, −inf]]; router picks 0 and 0 → regrets 1.5 and 0
    r = regret_at_cost(u, u_hat, costs)
    assert r.router == pytest.approx(0.75, abs=1e-15)
    np.testing.assert_allclose(r.per_model[:2], [0.75, 0.75], atol=1e-15)
    assert np.isinf(r.per_model[2])


def _dcd_like(n, seed):
    """Utilities like −DCD with a perfect pass column (0) appended."""
    rng = np.random.default_rng(seed)
    u = -np.abs(rng.normal(0.1, 0.05, size=(n, 4))) * np.array([1.0, 1.3, 0.9, 0.5])
    return np.hstack([u, np.zeros((n, 1))])


def test_reference_c_grid_on_a_few_rows_equals_enumeration():
    u_all = _dcd_like(400, 0)
    grid = grid_c(u_all, KINDS5)
    assert grid.size == 10 ** 5
    rng = np.random.default_rng(1)
    u = u_all[:3]
    u_hat = u + np.hstack([rng.normal(scale=0.03, size=(3, 4)), np.zeros((3, 1))])
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    np.testing.assert_allclose(got.per_model, per_model, atol=1e-12)


def test_reference_c_dep_grid_on_a_few_rows_equals_enumeration():
    u_all = _dcd_like(400, 2)
    grid = grid_c_dep(u_all, KINDS5)
    assert grid.columns == (0, 1, 2, 3) and grid.size == 20 ** 4
    rng = np.random.default_rng(2)
    u = u_all[:2]
    u_hat = u + rng.normal(scale=0.03, size=u.shape)
    got = grid_regret(u, u_hat, grid)
    router, per_model = brute_force(u, u_hat, grid)
    assert got.router == pytest.approx(router, abs=1e-12)
    np.testing.assert_allclose(got.per_model, per_model, atol=1e-12)


def test_grid_values_follow_the_reference_recipe():
    u_all = _dcd_like(500, 3)
    lo, hi = np.percentile(u_all, 25, axis=0), np.percentile(u_all, 75, axis=0)
    spread = hi - lo
    c = grid_c(u_all, KINDS5)
    min_c = np.min(spread[:-1])  # pass (last) excluded
    for j in range(5):
        assert np.array_equal(c.values[j], np.linspace(hi[j] - min_c * (11 / 10), hi[j], 10))
    dep = grid_c_dep(u_all, KINDS5)
    min_dep = np.min(spread[:3])  # the reference drops TripoSR (the last dependent column)
    assert min_dep != np.min(spread[:4])  # this data makes the quirk visible: TripoSR has the smallest spread
    for j in range(4):
        assert np.array_equal(dep.values[j], np.linspace(hi[j] - min_dep * (21 / 20), hi[j], 20))
    c0 = grid_c0(KINDS5)
    assert c0.columns == (0, 1, 2, 3) and c0.size == 1


def test_grid_c_needs_a_scanner_and_unknown_names_fail():
    u_all = _dcd_like(50, 0)[:, :4]
    with pytest.raises(InvalidInputError, match="scanner"):
        grid_c(u_all, [DEP] * 4)
    with pytest.raises(InvalidInputError, match="unknown cost subspace"):
        build_grid("c1", u_all, [DEP] * 4)


class ScoreFeatureRouter:
    """A real (if trivial) router for features that are the scores themselves: it predicts them back."""

    def __init__(self, name, noise=0.0):
        self.name, self.noise = name, noise

    def fit(self, X, S, objects, categories, kinds, higher_is_better, seed):
        self.k, self.hib = S.shape[1], higher_is_better
        self.mean = to_utility(S, higher_is_better).mean(axis=0)
        return self

    def predict_utilities(self, X):
        if self.name == "mean":
            return np.tile(self.mean, (len(X), 1))
        u = to_utility(X, self.hib) + self.noise * np.sin(np.arange(X.size)).reshape(X.shape)
        return np.hstack([u, np.tile(self.mean[X.shape[1]:], (len(X), 1))])


def test_evaluate_seed_oracle_mean_and_scanner():
    rng = np.random.default_rng(0)
    objects = np.repeat([f"obj{i:03d}" for i in range(40)], 3)
    S = np.abs(rng.normal(0.1, 0.05, size=(len(objects), 4)))
    kw = dict(objects=objects, categories=None, kinds=[DEP] * 4, higher_is_better=False,
              router_factory=ScoreFeatureRouter, seed=50, scanner="perfect",
              model_names=["Hunyuan3D", "InstantMesh", "TRELLIS", "TripoSR"])
    oracle = evaluate_seed(S, S, router_name="oracle", **kw)
    mean = evaluate_seed(S, S, router_name="mean", **kw)
    assert oracle.model_names[-1] == "scanner" and oracle.kinds[-1] == INV
    assert len(oracle.test_rows) == 8 * 3  # int(0.2 · 40) objects, 3 rows each
    for name in ("c0", "c", "c_dep"):
        assert oracle.subspaces[name].regret == pytest.approx(0.0, abs=1e-15)
        assert mean.subspaces[name].regret == mean.subspaces[name].baseline_regret > 0
    assert set(oracle.subspaces["c"].per_model) == set(oracle.model_names)
    for fam in ("latency", "memory", "latency_memory"):
        assert oracle.families[fam].curve.aiq >= mean.families[fam].curve.aiq
    assert oracle.families["latency"].norm_hi == 0.0  # the perfect scanner is the normalisation's max
    assert np.array_equal(oracle.c0_choice, oracle.c0_best)
    rows = oracle.evaluation_rows()
    assert {r["subspace"] for r in rows} == {"c0", "c", "c_dep", "latency", "memory", "latency_memory"}
    assert len(oracle.curve_rows()[0]["cost"]) == 10_000
    zooter = evaluate_seed(S, S, router_name="zooter", **kw)
    assert set(zooter.subspaces) == {"c0"} and not zooter.families and zooter.notes


def test_scanner_columns_and_sweeps_with_a_score_echo_router():
    rng = np.random.default_rng(1)
    objects = np.repeat([f"obj{i:03d}" for i in range(30)], 2)
    S = np.abs(rng.normal(0.1, 0.05, size=(len(objects), 4)))
    np.testing.assert_array_equal(invariant_scores(2, 4, False), [[0, 0.25, 0.5, 0.75]] * 2)
    np.testing.assert_array_equal(invariant_scores(1, 2, True), [[1.0, 0.5]])
    np.testing.assert_array_equal(invariant_scores(1, 2, False, "perfect"), [[0.0, 0.0]])
    data = RoutingData(S, S, objects, None, [DEP] * 4, ("a", "b", "c", "d"))
    points = [p for seed in (50, 51) for p in scalability_seed(data, seed, ScoreFeatureRouter, ("oracle", "mean"),
                                                              counts=(0, 3))]
    by = {(p["router"], p["n_invariant"], p["seed"], p["subspace"]): p for p in points}
    assert by[("mean", 0, 50, "c0")]["regret"] == by[("mean", 3, 50, "c0")]["regret"] == \
        by[("mean", 3, 50, "c0")]["baseline_regret"]
    assert by[("oracle", 3, 51, "c0")]["regret"] == 0.0 and by[("oracle", 3, 51, "c")]["regret"] == 0.0
    assert ("oracle", 0, 51, "c") not in by  # C needs a scanner: it starts at K = 1
    summary = {(r["router"], r["n_invariant"], r["subspace"]): r for r in scalability_summary(points)}
    assert summary[("mean", 3, "c0")]["normalized_mean"] == 1.0 and summary[("oracle", 0, "c0")]["regret_mean"] == 0
    hyper = sweep_seed(data, 50, ScoreFeatureRouter, SweepSpec("oracle", "noise", (0.0, 0.1)))
    assert [h["value"] for h in hyper] == [0.0, 0.1] and all(h["subspace"] == "c0" for h in hyper)
    assert hyper[0]["regret"] == 0.0 < hyper[1]["regret"]


def _brute_force_shares(u_hat, grid):
    costs = np.array(list(itertools.product(*grid.values)))
    pick = np.argmax(u_hat[None, :, list(grid.columns)] - costs[:, None, :], axis=2)  # N × rows
    return np.stack([(pick == j).mean(axis=0) for j in range(len(grid.columns))], axis=1)


@pytest.mark.parametrize("seed", range(3))
def test_choice_shares_equal_enumeration_and_sum_to_one(seed):
    rng = np.random.default_rng(seed)
    u_hat = rng.normal(size=(40, 4))
    u_hat[:5, 1] = u_hat[:5, 0]  # ties between columns
    grid = CostGrid("t", (0, 1, 3), tuple(np.sort(rng.normal(size=4)) for _ in range(3)))
    shares = grid_choice_shares(u_hat, grid)
    np.testing.assert_allclose(shares, _brute_force_shares(u_hat, grid), atol=1e-12)
    np.testing.assert_allclose(shares.sum(axis=1), 1.0)
    c0 = grid_choice_shares(u_hat, grid_c0([DEP] * 4))
    np.testing.assert_array_equal(c0.argmax(axis=1), u_hat.argmax(axis=1))


def test_fraction_weights_for_huge_grids_equal_the_exact_counts(monkeypatch):
    rng = np.random.default_rng(4)
    u = rng.normal(size=(30, 5))
    u_hat = u + rng.normal(scale=0.5, size=u.shape)
    values = [np.sort(rng.normal(size=4)) for _ in range(5)]
    values[4] = values[3].copy()  # identical grids and equal utilities below give tie groups
    u[:, 4], u_hat[:, 4] = u[:, 3], u_hat[:, 3]
    grid = CostGrid("t", tuple(range(5)), tuple(values))
    exact, exact_shares = grid_regret(u, u_hat, grid), grid_choice_shares(u_hat, grid)
    monkeypatch.setattr(regret_module, "_EXACT_COUNT_LIMIT", 0.0)  # force the path of grids beyond int64
    fraction = grid_regret(u, u_hat, grid)
    assert fraction.router == pytest.approx(exact.router, abs=1e-13)
    np.testing.assert_allclose(fraction.per_model, exact.per_model, atol=1e-13)
    np.testing.assert_allclose(grid_choice_shares(u_hat, grid), exact_shares, atol=1e-13)
    many = CostGrid("many", tuple(range(5)), tuple(np.linspace(0, 1, 10) for _ in range(5)))
    assert many.size == 10 ** 5
    assert CostGrid("huge", tuple(range(30)), tuple(np.zeros(10) for _ in range(30))).size == 10 ** 30
