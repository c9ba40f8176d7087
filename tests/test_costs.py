"""Cost vectors: weighted named costs, products, budgets, explicit vectors and CLI parsing."""

from __future__ import annotations

import numpy as np
import pytest

from scout.routing.runtime.costs import Budget, CostSpecError, cost_vector, explicit_cost_vector, parse_budgets, \
    parse_cost_spec, resolve_costs

# The paper's deferral costs (appendix C): latency in s, GPU memory in GB; the scanner has no GPU.
COSTS = {
    "hunyuan": {"latency_s": 30.0, "gpu_memory_gb": 6.0},
    "instant_mesh": {"latency_s": 10.0, "gpu_memory_gb": 24.0},
    "trellis": {"latency_s": 10.0, "gpu_memory_gb": 16.0},
    "triposr": {"latency_s": 0.5, "gpu_memory_gb": 6.0},
    "scanner": {"latency_s": 289.0, "gpu_memory_gb": 0.0},
}
MODELS = list(COSTS)


def test_weighted_sum_and_products():
    np.testing.assert_allclose(cost_vector(COSTS, {"latency_s": 0.01}), [0.3, 0.1, 0.1, 0.005, 2.89])
    np.testing.assert_allclose(cost_vector(COSTS, {"latency_s*gpu_memory_gb": 1.0}, models=MODELS[:4]),
                               [180, 240, 160, 3])
    np.testing.assert_allclose(cost_vector(COSTS, products={("latency_s", "gpu_memory_gb"): 0.5}, models=["trellis"]),
                               [80.0])
    np.testing.assert_allclose(cost_vector(COSTS, {"latency_s": 1.0, "gpu_memory_gb": 2.0}, models=["triposr"]),
                               [12.5])


def test_budgets_make_models_infeasible():
    c = cost_vector(COSTS, {"latency_s": 0.01}, budgets={"gpu_memory_gb": 16})
    assert np.isinf(c[1]) and np.isfinite(np.delete(c, 1)).all()
    c = cost_vector(COSTS, {}, budgets="gpu_memory_gb<16,latency_s<=100")
    np.testing.assert_array_equal(np.isinf(c), [False, True, True, False, True])
    assert parse_budgets(["latency_s>1"]) == (Budget("latency_s", ">", 1.0),)


def test_parse_cost_spec():
    weights, budgets = parse_cost_spec("latency_s=0.01, gpu_memory_gb = 0.1,latency_s*gpu_memory_gb=1e-3,gpu_memory_gb<=16")
    assert weights == {("latency_s",): 0.01, ("gpu_memory_gb",): 0.1, ("latency_s", "gpu_memory_gb"): 1e-3}
    assert budgets == (Budget("gpu_memory_gb", "<=", 16.0),)
    assert str(budgets[0]) == "gpu_memory_gb<=16"


@pytest.mark.parametrize("spec, message", [
    ("latency_s=abc", "not a number"),
    ("latency_s=0.1,,memory=1", "empty item"),
    ("latency_s", "neither"),
    ("gpu_memory_gb<=big", "not a number"),
    ("latency_s=1,latency_s=2", "twice"),
    ("latency_s=nan", "finite"),
])
def test_parse_errors_are_clear(spec, message):
    with pytest.raises(CostSpecError, match=message):
        parse_cost_spec(spec)


def test_missing_costs_name_the_model_and_cost():
    with pytest.raises(CostSpecError, match="'scanner' has no cost 'peak_memory_gb'"):
        cost_vector({"scanner": {"latency_s": 289.0}}, {"peak_memory_gb": 1.0})
    with pytest.raises(CostSpecError, match="no declared or measured costs"):
        cost_vector(COSTS, {"latency_s": 1.0}, models=["unknown"])


def test_explicit_vectors():
    np.testing.assert_array_equal(explicit_cost_vector({"trellis": np.inf, "triposr": 0.1}, MODELS, default=0.0),
                                  [0, 0, np.inf, 0.1, 0])
    np.testing.assert_array_equal(explicit_cost_vector([1, 2, 3, 4, 5], MODELS), [1, 2, 3, 4, 5])
    with pytest.raises(CostSpecError, match="missing"):
        explicit_cost_vector({"trellis": 1.0}, MODELS)
    with pytest.raises(CostSpecError, match="unknown models"):
        explicit_cost_vector({"zero123": 1.0}, MODELS, default=0.0)
    with pytest.raises(CostSpecError, match="needs 5 entries"):
        explicit_cost_vector([1, 2], MODELS)
    with pytest.raises(CostSpecError, match="finite or \\+inf"):
        explicit_cost_vector([1, 2, 3, 4, -np.inf], MODELS)


def test_resolve_costs_tells_model_names_from_cost_names():
    np.testing.assert_array_equal(resolve_costs(None, MODELS, COSTS), np.zeros(5))
    np.testing.assert_array_equal(resolve_costs("trellis=inf", MODELS, COSTS), [0, 0, np.inf, 0, 0])
    np.testing.assert_allclose(resolve_costs({"latency_s": 0.01}, MODELS, COSTS), [0.3, 0.1, 0.1, 0.005, 2.89])
    c = resolve_costs("latency_s=0.01,gpu_memory_gb<=16", MODELS, COSTS, budgets={"latency_s": 100})
    np.testing.assert_array_equal(np.isinf(c), [False, True, False, False, True])
    np.testing.assert_array_equal(resolve_costs(np.arange(5.0), MODELS), np.arange(5.0))
    with pytest.raises(CostSpecError, match="mix model names and cost names"):
        resolve_costs({"trellis": 1.0, "latency_s": 0.1}, MODELS, COSTS)


@pytest.mark.parametrize("spec", ["triposr=-5", "latency_s=-0.01", "latency_s*gpu_memory_gb=-1"])
def test_negative_costs_and_weights_are_refused(spec):
    """The issue's finding: --cost lathe=-5 picked lathe 'at cost -5'."""
    with pytest.raises(CostSpecError, match="is negative; costs and weights must be >= 0"):
        resolve_costs(spec, MODELS, COSTS)
    with pytest.raises(CostSpecError, match="must be finite and >= 0"):
        cost_vector({"m": {"latency_s": -1000.0}}, {"latency_s": 1.0})
    assert parse_budgets("latency_s>-1") == (Budget("latency_s", ">", -1.0),)  # a limit, not a cost


def test_costs_name_models_with_configurations():
    """`--cost scanner-tsdf@16=1` was refused, so scanners could not be costed from the CLI."""
    models = ["lathe", "scanner-tsdf@16", "Ext+Box"]
    np.testing.assert_array_equal(resolve_costs("scanner-tsdf@16=1,Ext+Box=inf", models), [0, 1, np.inf])
    assert parse_cost_spec("scanner-tsdf@16<=3")[1] == (Budget("scanner-tsdf@16", "<=", 3.0),)
