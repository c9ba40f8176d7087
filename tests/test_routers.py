"""Routers: fit/predict contract, learning on structured data, SCOUT's decoupling and proxy weights, select."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from scout.errors import InvalidInputError
from scout.routing.base import InfeasibleCostsError, RetrainRequiredError, UnsupportedCostError
from scout.routing.defaults import metric_defaults
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.learners.tag_smoothing import smooth_by_category
from scout.routing.registry import ROUTERS, UnknownRouterError, make_router, router_class
from scout.routing.routers.reference_points import OracleNeedsScoresError
from scout.routing.routers.scout import fold_statistics, proxy_weights
from scout.routing.view_invariant import FixedScore, ObjectKNNScore, ObjectRidgeScore

torch.set_num_threads(1)  # tiny networks: threads only add overhead on a shared 2-core machine

# Small-data settings so the networks learn something from 480 rows in a few dozen steps.
FAST = {
    "scout": {"lr": 1e-2, "epochs": 20, "T": 0.05},
    "scout-nodc": {"lr": 1e-2, "epochs": 20, "T": 0.05},
    "zooter": {"lr": 1e-2, "epochs": 20, "T": 0.05},
    "routerdc": {"steps": 60},
    "mlp": {"lr": 1e-2, "epochs": 20},
    "mf": {"epochs": 5},
    "always": {"model": "model1"},
}


@pytest.fixture(scope="module")
def data():
    full = synthetic_scores(n_objects=60, views=10, d=32, seed=1)
    train = np.isin(full.objects, np.unique(full.objects)[:48])
    return full.rows(train), full.rows(~train)


def fit(name, train, seed=0, **overrides):
    router = make_router(name, **{**FAST.get(name, {}), **overrides})
    return router.fit(train.X, train.S, train.objects, train.categories, train.kinds, train.higher_is_better,
                      seed=seed, names=train.names)


@pytest.fixture(scope="module")
def fitted(data):
    train, _ = data
    return {name: fit(name, train) for name in ROUTERS}


def c0_regret(U, S):
    """Mean regret among the viewpoint-dependent columns (first four) with zero costs."""
    u = -S[:, :4]
    pick = U[:, :4].argmax(axis=1)
    return float((u.max(axis=1) - u[np.arange(len(u)), pick]).mean())


@pytest.mark.parametrize("name", sorted(ROUTERS))
def test_each_router_fits_and_predicts(fitted, data, name):
    _, test = data
    router = fitted[name]
    assert router.names == list(test.names)
    U = router.predict_utilities_oracle(test.S) if name == "oracle" else router.predict_utilities(test.X)
    assert U.shape == test.S.shape
    if name == "always":
        assert np.isfinite(U[:, 1]).all() and np.isneginf(np.delete(U, 1, axis=1)).all()
    elif name == "routerdc":
        assert np.isfinite(U[:, :4]).all() and np.isneginf(U[:, 4]).all()
    else:
        assert np.isfinite(U).all()


def test_learned_routers_beat_input_agnostic(fitted, data):
    _, test = data
    mean = c0_regret(fitted["mean"].predict_utilities(test.X), test.S)
    for name in ("scout", "scout-nodc", "knn", "lr", "mlp"):
        regret = c0_regret(fitted[name].predict_utilities(test.X), test.S)
        assert regret < 0.8 * mean, (name, regret, mean)


def test_fit_is_deterministic_and_follows_the_seed(data):
    train, test = data
    a = fit("scout", train, seed=3).predict_utilities(test.X)
    b = fit("scout", train, seed=3).predict_utilities(test.X)
    c = fit("scout", train, seed=4).predict_utilities(test.X)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_fit_leaves_torch_global_rng_alone(data):
    train, _ = data
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    fit("mlp", train, epochs=1)
    np.testing.assert_array_equal(torch.rand(3).numpy(), expected.numpy())


def test_scout_dependent_utilities_ignore_view_invariant_columns(fitted, data):
    train, test = data
    with_scanner = fitted["scout"]
    without = make_router("scout", **FAST["scout"]).fit(
        train.X, train.S[:, :4], train.objects, train.categories, train.kinds[:4], False, seed=0,
        names=train.names[:4])
    dep = with_scanner.predict_utilities(test.X)[:, :4]
    np.testing.assert_array_equal(dep, without.predict_utilities(test.X))
    # add, re-score and remove view-invariant methods at run time: p-hat and dependent utilities stay put
    added = without.with_view_invariant("laser", 0.05)
    rescored = added.with_view_invariant("laser", ObjectRidgeScore().fit(train.X, train.S[:, 4], train.objects))
    removed = with_scanner.without_view_invariant("scanner0")
    for router in (added, rescored, removed):
        np.testing.assert_array_equal(router.predict_utilities(test.X)[:, :4], dep)
    assert added.names[-1] == "laser" and np.all(added.predict_utilities(test.X)[:, 4] == -0.05)
    assert removed.names == list(train.names[:4])
    assert with_scanner.names == list(train.names)  # the original is untouched


def test_view_invariant_default_is_the_training_mean(fitted, data):
    train, test = data
    per_object = {o: s for o, s in zip(train.objects, train.S[:, 4])}
    expected = -np.mean(list(per_object.values()))
    np.testing.assert_allclose(fitted["scout"].predict_utilities(test.X)[:, 4], expected)


def test_coupled_routers_need_retraining_for_new_scanners(fitted):
    for name in ("scout-nodc", "zooter"):
        with pytest.raises(RetrainRequiredError, match="retraining"):
            fitted[name].with_view_invariant("laser", 0.0)


def test_dependent_column_cannot_become_view_invariant(fitted):
    with pytest.raises(InvalidInputError, match="viewpoint-dependent"):
        fitted["scout"].with_view_invariant("model0", 0.1)


def test_proxy_statistics_and_weights_match_the_formula():
    rng = np.random.default_rng(0)
    T = 0.2
    U = -rng.uniform(0.1, 0.6, size=(200, 4))
    p_true = np.exp(U / T) / np.exp(U / T).sum(axis=1, keepdims=True)
    p_hat = np.abs(p_true + rng.normal(scale=[0.01, 0.03, 0.05, 0.1], size=p_true.shape))
    p_hat /= p_hat.sum(axis=1, keepdims=True)
    r2, s2, log_e = fold_statistics(U, p_hat, T)
    z = np.exp(U / T).sum(axis=1)
    for j in range(4):
        assert r2[j] == pytest.approx(np.corrcoef(p_true[:, j], p_hat[:, j])[0, 1] ** 2, rel=1e-10)
        assert s2[j] == pytest.approx(p_hat[:, j].var(), rel=1e-12)
        assert np.exp(log_e[j]) == pytest.approx(np.mean(z ** 4 / np.exp(U[:, j] / T) ** 2), rel=1e-10)
    raw = 1.0 / (s2 * (1.0 - r2 + 1e-8) * np.exp(log_e) + 1e-8)
    np.testing.assert_allclose(proxy_weights(r2, s2, log_e), raw / raw.sum(), rtol=1e-12)


def test_proxy_weights_survive_extreme_scales():
    w = proxy_weights(np.array([0.5, 0.9, 0.1]), np.array([1e-3, 1e-4, 0.0]), np.array([900.0, 1000.0, 5.0]))
    assert np.isfinite(w).all() and w.sum() == pytest.approx(1.0)
    assert np.argmax(w) == 2  # zero variance: weight limited only by the 1e-8 guard


def test_scout_records_cv_weights_and_ablation_modes(fitted, data):
    train, test = data
    diag = fitted["scout"].diagnostics
    assert len(diag["weights"]) == 4 and sum(diag["weights"]) == pytest.approx(1.0)
    assert len(diag["r2"]) == 4
    onehot = fit("scout", train, z_mode="onehot")
    assert sorted(onehot.diagnostics["weights"]) == [0.0, 0.0, 0.0, 1.0]
    equal = fit("scout", train, z_mode="equal")
    assert equal.diagnostics["weights"] == [0.25] * 4
    true_z = fit("scout", train, z_mode="true")
    no_smoothing = fit("scout", train, smoothing=False)
    base = fitted["scout"].predict_utilities(test.X)
    for variant in (onehot, equal, true_z, no_smoothing):
        U = variant.predict_utilities(test.X)
        assert np.isfinite(U).all() and not np.array_equal(U, base)
    # the p-hat network does not depend on the z mode
    np.testing.assert_array_equal(equal.log_p(test.X), fitted["scout"].log_p(test.X))


def test_scout_needs_enough_objects_for_its_folds(data):
    train, _ = data
    few = train.rows(np.isin(train.objects, np.unique(train.objects)[:3]))
    with pytest.raises(InvalidInputError, match="5-fold"):
        fit("scout", few)


@pytest.mark.parametrize("name", ["scout", "lr", "knn", "scout-nodc", "mean"])
def test_select_matches_brute_force(fitted, data, name):
    _, test = data
    router = fitted[name]
    U = router.predict_utilities(test.X)
    rng = np.random.default_rng(7)
    for _ in range(20):
        costs = rng.uniform(-0.05, 0.2, size=5)
        costs[rng.random(5) < 0.3] = np.inf
        if np.isinf(costs).all():
            costs[2] = 0.0
        expected = []
        for row in U:
            best, best_j = -np.inf, None
            for j in range(5):
                if np.isfinite(costs[j]) and (best_j is None or row[j] - costs[j] > best):
                    best, best_j = row[j] - costs[j], j
            expected.append(best_j)
        np.testing.assert_array_equal(router.select(test.X, costs), expected)


def test_select_refuses_bad_and_infeasible_costs(fitted, data):
    _, test = data
    router = fitted["scout"]
    with pytest.raises(InfeasibleCostsError, match="no model is feasible"):
        router.select(test.X, np.full(5, np.inf))
    with pytest.raises(InvalidInputError, match="shape"):
        router.select(test.X, np.zeros(4))
    with pytest.raises(InvalidInputError, match="finite or \\+inf"):
        router.select(test.X, [0, 0, np.nan, 0, 0])
    with pytest.raises(InfeasibleCostsError):
        fitted["always"].select(test.X, [0, np.inf, 0, 0, 0])
    np.testing.assert_array_equal(fitted["always"].select(test.X, [np.inf, 5, np.inf, 0, 0]), 1)


def test_rank_only_routers_take_c0_costs_only(fitted, data):
    _, test = data
    c0 = [0, 0, 0, 0, np.inf]
    for name in ("zooter", "routerdc"):
        assert fitted[name].select(test.X, c0).max() < 4
        with pytest.raises(UnsupportedCostError, match="only ranks"):
            fitted[name].select(test.X, [0.1, 0, 0, 0, np.inf])
    np.testing.assert_array_equal(fitted["zooter"].select(test.X, c0),
                                  fitted["scout-nodc"].select(test.X, c0))
    with pytest.raises(UnsupportedCostError, match="view-invariant"):
        fitted["routerdc"].select(test.X, [0, 0, 0, 0, 0])


def test_knn_matches_sklearn(fitted, data):
    from sklearn.neighbors import KNeighborsRegressor

    train, test = data
    expected = KNeighborsRegressor(n_neighbors=40).fit(train.X, train.S[:, :4]).predict(test.X)
    np.testing.assert_allclose(fitted["knn"].predict_utilities(test.X)[:, :4], -expected, rtol=1e-6, atol=1e-9)


def test_lr_matches_sklearn_ridge(fitted, data):
    from sklearn.linear_model import Ridge

    train, test = data
    expected = Ridge(alpha=1e4).fit(train.X, train.S[:, :4]).predict(test.X)
    np.testing.assert_allclose(fitted["lr"].predict_utilities(test.X)[:, :4], -expected, rtol=1e-5, atol=1e-6)


def test_oracle_uses_true_scores(fitted, data):
    _, test = data
    oracle = fitted["oracle"]
    with pytest.raises(OracleNeedsScoresError, match="predict_utilities_oracle"):
        oracle.predict_utilities(test.X)
    np.testing.assert_array_equal(oracle.select_oracle(test.S, [0, 0, 0, 0, np.inf]), test.S[:, :4].argmin(axis=1))


def test_make_router_defaults_and_overrides():
    assert make_router("scout", metric="dcd").params["T"] == 1.0
    assert make_router("scout", metric="dcd", profile="ycb").params["beta"] == 0.5
    assert make_router("scout-nodc", metric="iou").params["T"] == 2.0
    assert make_router("scout", metric="cd_l2", T=0.3).params["T"] == 0.3
    assert make_router("scout-nodc").params["epochs"] == 25
    assert metric_defaults("knn", "iou") == {}
    assert make_router("always:model2").params["model"] == "model2"
    with pytest.raises(InvalidInputError, match=r"no settings \['alpah'\].*alpha \(float"):
        make_router("lr", alpah=3)
    with pytest.raises(UnknownRouterError, match="known"):
        make_router("gpt-router")
    with pytest.raises(InvalidInputError, match="profile"):
        make_router("scout", metric="dcd", profile="bigbird")


def test_registry_entries_name_the_class_registered_under_them():
    for name in ROUTERS:
        assert router_class(name).name == name, ROUTERS[name]
    assert router_class("always:model2").name == "always"


def test_tag_smoothing_keeps_rows_without_category():
    Y = np.array([[1.0, 0.0], [3.0, 2.0], [5.0, 5.0]])
    cats = np.array(["a", "a", None], dtype=object)
    out = smooth_by_category(Y, cats, 0.5)
    np.testing.assert_allclose(out, [[1.5, 0.5], [2.5, 1.5], [5.0, 5.0]])


def test_view_invariant_estimators_learn_object_scores(data):
    train, test = data
    truth = test.S[:, 4]
    mean_error = np.abs(truth - train.S[:, 4].mean()).mean()
    for scorer in (ObjectRidgeScore(alpha=10.0), ObjectKNNScore(k=3)):
        predicted = scorer.fit(train.X, train.S[:, 4], train.objects).predict(test.X)
        assert np.abs(predicted - truth).mean() < mean_error, scorer.kind
    assert np.all(FixedScore(0.2).predict(test.X) == 0.2)


@pytest.mark.parametrize("name", ["scout", "lr", "knn", "mean"])
def test_higher_is_better_scores_give_the_same_utilities_shifted(fitted, data, name):
    """With S' = 1 - S (higher is better) every utility is u + 1: direction and SCOUT's log-space shift agree."""
    train, test = data
    router = make_router(name, **FAST.get(name, {})).fit(
        train.X, 1.0 - train.S, train.objects, train.categories, train.kinds, True, seed=0, names=train.names)
    np.testing.assert_allclose(router.predict_utilities(test.X), fitted[name].predict_utilities(test.X) + 1.0,
                               rtol=0, atol=1e-5)


def test_fit_without_categories_skips_smoothing(data):
    train, test = data
    no_tags = make_router("scout-nodc", **FAST["scout-nodc"]).fit(
        train.X, train.S, train.objects, None, train.kinds, False, seed=0, names=train.names)
    unsmoothed = fit("scout-nodc", train, smoothing=False)
    np.testing.assert_array_equal(no_tags.predict_utilities(test.X), unsmoothed.predict_utilities(test.X))


@pytest.mark.parametrize("shape", [(300, 40), (30, 120)])
def test_fit_ridge_matches_sklearn_for_tall_and_wide_features(shape):
    """Primal (n >= d) and dual (n < d) Cholesky solves give sklearn Ridge's coefficients and intercepts."""
    from sklearn.linear_model import Ridge

    from scout.routing.learners.ridge import fit_ridge

    rng = np.random.default_rng(3)
    X = (rng.normal(size=shape) + 5.0).astype(np.float32)  # an offset: centring matters
    Y = X[:, :3].astype(np.float64) @ rng.normal(size=(3, 2)) + rng.normal(scale=0.1, size=(shape[0], 2))
    expected = Ridge(alpha=7.0).fit(X.astype(np.float64), Y)
    coef, intercept = fit_ridge(X, Y, 7.0)
    np.testing.assert_allclose(coef, expected.coef_, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(intercept, expected.intercept_, rtol=1e-4, atol=1e-5)
    coef1, intercept1 = fit_ridge(X, Y[:, 1], 7.0)  # one target: d coefficients and a scalar intercept
    assert coef1.shape == (shape[1],) and np.ndim(intercept1) == 0
    np.testing.assert_allclose(coef1, expected.coef_[1], rtol=1e-4, atol=1e-6)


def test_mf_scores_are_the_bilinear_reference_form():
    """s(x, m) = w . ((P x) * e_m) + b, computed as x . (P^T (w * e_m)) + b: the same function."""
    from scout.routing.routers.matrix_factorization import BilinearScorer

    torch.manual_seed(0)
    net = BilinearScorer(24, 4, 8)
    x, ids = torch.randn(10, 24), torch.arange(10) % 4
    with torch.no_grad():
        reference = net.linear(net.prompt_proj(x) * net.model_embeddings(ids)).squeeze(-1)
        np.testing.assert_allclose(net(x, ids).numpy(), reference.numpy(), rtol=1e-5, atol=1e-6)
        every = net.all_models(x)
        np.testing.assert_allclose(every[torch.arange(10), ids].numpy(), reference.numpy(), rtol=1e-5, atol=1e-6)


def test_memo_reuses_only_identical_inputs():
    from scout.routing.learners.memo import content_digest, memoized

    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    assert content_digest(a) == content_digest(a.copy())
    assert content_digest(a) != content_digest(a.reshape(4, 3)) != content_digest(a.astype(np.float64))
    b = a.copy()
    b[2, 3] += 1
    assert content_digest(a) != content_digest(b)
    calls = []
    assert memoized(("test", content_digest(a)), lambda: calls.append(1) or 5) == 5
    assert memoized(("test", content_digest(a.copy())), lambda: calls.append(1) or 6) == 5
    assert len(calls) == 1


def test_zooter_reuses_the_scout_nodc_network_exactly(fitted, data):
    train, test = data
    fresh = fit("zooter", train)  # fitted after scout-nodc on the same rows: a memo hit
    np.testing.assert_array_equal(fresh.predict_utilities(test.X), fitted["scout-nodc"].predict_utilities(test.X))
    other = fit("zooter", train, seed=5)
    assert not np.array_equal(other.predict_utilities(test.X), fresh.predict_utilities(test.X))


def test_knn_blocks_give_the_same_neighbours_as_one_pass():
    """Queries split over GEMM blocks and re-ranking chunks get exactly the neighbours of a brute-force float64 pass."""
    from scout.routing.learners import nearest

    rng = np.random.default_rng(4)
    train = rng.normal(size=(500, 16)).astype(np.float32)
    Y = rng.normal(size=(500, 3))
    queries = rng.normal(size=(nearest._BLOCK + 37, 16)).astype(np.float32)
    dist = ((queries[:, None, :].astype(np.float64) - train[None].astype(np.float64)) ** 2).sum(axis=2)
    expected = Y[np.argsort(dist, axis=1, kind="stable")[:, :7]].mean(axis=1)
    np.testing.assert_allclose(nearest.knn_mean(train, nearest.sq_norms(train), Y, queries, 7), expected,
                               rtol=1e-12, atol=1e-12)

