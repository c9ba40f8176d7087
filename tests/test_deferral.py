"""λ sweeps against per-λ brute force; frontier, AIQ (paper, trapezoid, RouterBench) on hand-computed cases."""

import numpy as np
import pytest

from scout.errors import InvalidInputError
from scout.routing.evaluation.deferral import (
    LATENCY_MEMORY, CostFamily, Frontier, aiq_routerbench, aiq_step, aiq_trapezoid, deferral_curve,
    nondecreasing_hull, paper_family, pareto_frontier, sweep_family, utility_bounds, zero_router_aiq_routerbench,
)

DEP, INV = "viewpoint_dependent", "view_invariant"
KINDS5 = [DEP] * 4 + [INV]


def brute_sweep(u, u_hat, family):
    """The reference loop: for each λ, argmax(û − λc), mean true utility and mean cost of the choices."""
    cols = list(family.columns)
    uf, hf = u[:, cols], u_hat[:, cols]
    picks = np.stack([np.argmax(hf - family.costs * lam, axis=1) for lam in family.lambdas])
    util = np.array([uf[np.arange(len(uf)), p].mean() for p in picks])
    cost = np.array([family.costs[p].mean() for p in picks])
    return util, cost


def _data(n, seed):
    rng = np.random.default_rng(seed)
    u = -np.abs(rng.normal(0.1, 0.05, size=(n, 5)))
    u[:, 4] = 0.0
    u_hat = u + rng.normal(scale=0.02, size=u.shape)
    u_hat[:, 4] = 0.0
    return u, u_hat


@pytest.mark.parametrize("name", ["latency", "memory", "latency_memory"])
def test_paper_family_sweep_equals_brute_force(name):
    u, u_hat = _data(200, 0)
    fam = paper_family(name, KINDS5)
    assert len(fam.lambdas) == 10_000
    got = sweep_family(u, u_hat, fam)
    util, cost = brute_sweep(u, u_hat, fam)
    np.testing.assert_allclose(got.router_utility, util, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got.router_cost, cost, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got.model_cost, fam.costs)
    assert len(np.unique(got.router_cost)) > 50  # the sweep really moves along the cost axis


def test_the_paper_vectors_keep_the_papers_grids_and_a_pools_own_costs_get_a_grid_that_spans_them():
    for name, end in (("latency", 0.3), ("memory", 0.25), ("latency_memory", 0.025)):
        assert paper_family(name, KINDS5).lambdas[-1] == end
    u, u_hat = _data(200, 0)
    ram = [0.66, 0.70, 0.67, 0.69]  # GB: CPU models' measured RAM, a span of 0.04 GB
    sweep = sweep_family(u, u_hat, paper_family("memory", KINDS5, ram))
    assert sweep.router_cost[0] > min(ram) and sweep.router_cost[-1] == min(ram)  # from best to the cheapest
    assert len(np.unique(sweep.router_cost)) > 20
    # the same costs in MB: the same curve on a scaled cost axis, so the same AIQ in all three forms
    curves = []
    for scale in (1.0, 1000.0):
        fam = paper_family("memory", KINDS5, [c * scale for c in ram])
        lo, hi = utility_bounds(u, KINDS5, fam)
        curves.append(deferral_curve("memory", sweep_family(u, u_hat, fam), lo, hi))
    gb, mb = curves
    np.testing.assert_allclose(mb.cost, gb.cost * 1000.0, rtol=1e-12)
    for aiq in ("aiq", "aiq_trapezoid", "aiq_routerbench"):
        assert getattr(mb, aiq) == pytest.approx(getattr(gb, aiq), abs=1e-9)


def test_sweep_ties_and_parallel_near_equal_lines():
    rng = np.random.default_rng(1)
    u = rng.integers(-5, 1, size=(300, 5)).astype(float)
    u_hat = rng.integers(-5, 1, size=(300, 5)).astype(float)
    u_hat[:50, 2] = np.nextafter(u_hat[:50, 1], np.inf)  # 1 ulp apart on equal-cost columns: the fragile path
    fam = CostFamily("t", np.array([3.0, 1.0, 1.0, 0.0, 2.0]), (0, 1, 2, 3, 4), np.linspace(0, 3, 601))
    got = sweep_family(u, u_hat, fam)
    util, cost = brute_sweep(u, u_hat, fam)
    np.testing.assert_allclose(got.router_utility, util, atol=1e-14)
    np.testing.assert_allclose(got.router_cost, cost, atol=1e-14)


def test_sweep_with_ruled_out_predictions():
    u, u_hat = _data(150, 4)
    rng = np.random.default_rng(4)
    u_hat[rng.random(u_hat.shape) < 0.3] = -np.inf
    u_hat[:5] = -np.inf
    fam = paper_family("latency", KINDS5)
    got = sweep_family(u, u_hat, fam)
    util, cost = brute_sweep(u, u_hat, fam)
    np.testing.assert_allclose(got.router_utility, util, atol=1e-14)
    np.testing.assert_allclose(got.router_cost, cost, atol=1e-12)


def test_sweep_rejects_unsorted_lambdas():
    u, u_hat = _data(10, 0)
    fam = CostFamily("t", np.array([1.0, 2.0]), (0, 1), np.array([0.0, 0.2, 0.1]))
    with pytest.raises(InvalidInputError, match="increasing"):
        sweep_family(u, u_hat, fam)


def test_families_follow_the_paper():
    assert LATENCY_MEMORY.tolist() == [180, 240, 160, 3]
    lat = paper_family("latency", KINDS5)
    assert lat.columns == (0, 1, 2, 3, 4) and lat.costs[-1] == 289 and lat.lambdas[-1] == 0.3
    mem = paper_family("memory", KINDS5)
    assert mem.columns == (0, 1, 2, 3) and mem.lambdas[-1] == 0.25
    with pytest.raises(InvalidInputError, match="scanner"):
        paper_family("latency", [DEP] * 4)
    with pytest.raises(InvalidInputError, match="costs"):
        paper_family("memory", [DEP] * 3)


def test_pareto_frontier_dedupes_sorts_and_extends():
    f = pareto_frontier(np.array([2.0, 1.0, 2.0, 3.0, 4.0]), np.array([0.5, 0.2, 0.6, 0.55, 0.7]), last_cost=6.0)
    np.testing.assert_array_equal(f.cost, [1.0, 2.0, 4.0, 6.0])
    np.testing.assert_array_equal(f.utility, [0.2, 0.6, 0.7, 0.7])


def test_aiq_hand_computed():
    f = pareto_frontier(np.array([1.0, 2.0, 4.0]), np.array([0.2, 0.5, 0.6]), last_cost=5.0)
    # step: 0.2·1 + 0.5·2 + 0.6·1 = 1.8 over the frontier's range 5 − 1 = 4
    assert aiq_step(f) == pytest.approx(1.8 / 4, abs=1e-15)
    # trapezoid: 0.35 + 1.1 + 0.6 = 2.05 over 4
    assert aiq_trapezoid(f) == pytest.approx(2.05 / 4, abs=1e-15)
    assert np.isnan(aiq_step(Frontier(np.array([1.0]), np.array([0.3]))))


def test_routerbench_hull_and_aiq_hand_computed():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([0.0, 0.2, 0.8, 0.9, 0.5])  # (1, 0.2) lies below the chord (0,0)–(2,0.8); (4, 0.5) after the peak
    hull = nondecreasing_hull(x, y)
    np.testing.assert_array_equal(hull.cost, [0.0, 2.0, 3.0])
    np.testing.assert_array_equal(hull.utility, [0.0, 0.8, 0.9])
    # trapezoids: 0.8 + 0.85 + flat 0.9 to max 5 → 0.8 + 0.85 + 1.8 = 3.45, divided by max_cost 5
    assert aiq_routerbench(x, y, max_cost=5.0) == pytest.approx(3.45 / 5, abs=1e-15)


def test_zero_router_on_hand_computed_models():
    # Two models and a constant-prediction (input-agnostic) router that knows their means exactly:
    # cheap model (cost 1, utility −2), expensive one (cost 3, utility −1); norm lo = −3, hi = −1.
    u = np.array([[-2.0, -1.0], [-2.0, -1.0]])
    fam = CostFamily("t", np.array([1.0, 3.0]), (0, 1), np.linspace(0, 1, 101))
    sweep = sweep_family(u, u.copy(), fam)
    curve = deferral_curve("t", sweep, lo=-3.0, hi=-1.0)
    # λ < 0.5 picks the expensive model (cost 3, y 1.0), λ > 0.5 the cheap one (cost 1, y 0.5);
    # the trapezoid between them: (0.5 + 1)/2 · 2 = 1.5 over the range 2 → 0.75 (linear mixing)
    assert curve.aiq_trapezoid == pytest.approx(0.75, abs=1e-15)
    assert curve.aiq == pytest.approx(0.5, abs=1e-15)  # step: 0.5 held from cost 1 to 3
    # RouterBench Zero router: hull of (1, 0.5), (3, 1) extended to 3, trapezoid 1.5 / max 3
    assert zero_router_aiq_routerbench(curve) == pytest.approx(0.5, abs=1e-15)


def test_utility_bounds_with_perfect_scanner_is_zero_max():
    u, _ = _data(100, 3)
    lo, hi = utility_bounds(u, KINDS5, paper_family("latency", KINDS5))
    assert hi == 0.0 and lo == pytest.approx(u[:, :4].min(axis=1).mean())
    lo_m, hi_m = utility_bounds(u, KINDS5, paper_family("memory", KINDS5))
    assert lo_m == lo and hi_m == pytest.approx(u[:, :4].max(axis=1).mean())


def test_aiq_of_a_zero_cost_family_is_undefined_not_an_error():
    from scout.routing.evaluation.deferral import aiq_routerbench

    assert np.isnan(aiq_routerbench(np.zeros(3), np.array([0.2, 0.5, 0.5]), 0.0))
