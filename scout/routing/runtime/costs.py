"""Cost vectors from named per-model costs (paper §3.1: arbitrary c in R^k, +inf for infeasible models).

c_j = sum_d lambda_d * cost_{j,d} + sum_p lambda_p * prod_{d in p} cost_{j,d}, then +inf wherever
model j breaks a hard budget (e.g. ``gpu_memory_gb<=16``). Cost names are free-form
(``latency_s``, ``peak_memory_gb``, ``gpu_memory_gb``, ``capture_s``, ...): whatever the model pool
declares or the pipeline measured. CLI form: ``latency_s=0.01,gpu_memory_gb=0.1,latency_s*gpu_memory_gb=0.001,
gpu_memory_gb<=16``; an explicit per-model vector uses model names as keys: ``trellis=0.2,hunyuan=inf``,
``scanner-tsdf@16=1`` (a name may hold every character a model name may: letters, digits, ``._-@+``). Costs and
weights are never negative: a negative cost would make a model more attractive the more it costs.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from scout.errors import InvalidInputError

_OPS: dict[str, Callable[[float, float], bool]] = {
    "<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt}
_NAME = r"[A-Za-z0-9][A-Za-z0-9_.@+\-]*"  # a cost name or a model name (scout.ids.check_model_name's characters)
_BUDGET = re.compile(rf"^\s*({_NAME})\s*(<=|>=|<|>)\s*(\S+)\s*$")
_WEIGHT = re.compile(rf"^\s*({_NAME}(?:\s*\*\s*{_NAME})*)\s*=\s*(\S+)\s*$")


class CostSpecError(InvalidInputError):
    """A cost specification (string, weights, budgets or vector) cannot be used."""


@dataclass(frozen=True)
class Budget:
    """A hard limit on one named cost: a model whose cost breaks it gets cost +inf."""

    name: str
    op: str
    limit: float

    def allows(self, value: float) -> bool:
        return _OPS[self.op](value, self.limit)

    def __str__(self) -> str:
        return f"{self.name}{self.op}{self.limit:g}"


@dataclass(frozen=True)
class CostModel:
    """Weights of named costs and of their products, plus hard budgets."""

    weights: Mapping[tuple[str, ...], float] = field(default_factory=dict)  # ("latency_s",) or a product tuple
    budgets: tuple[Budget, ...] = ()

    def vector(self, model_costs: Mapping[str, Mapping[str, float]], models: Sequence[str]) -> np.ndarray:
        """The cost vector of ``models`` (in that order)."""
        out = np.zeros(len(models), dtype=np.float64)
        for j, model in enumerate(models):
            costs = model_costs.get(model)
            if costs is None:
                raise CostSpecError(f"model {model!r} has no declared or measured costs; known models: "
                                    f"{sorted(model_costs)}")
            for names, weight in self.weights.items():
                out[j] += weight * math.prod(_cost_of(model, costs, name) for name in names)
            if any(not b.allows(_cost_of(model, costs, b.name)) for b in self.budgets):
                out[j] = np.inf
        return out


def _cost_of(model: str, costs: Mapping[str, float], name: str) -> float:
    if name not in costs:
        raise CostSpecError(f"model {model!r} has no cost {name!r} (it has {sorted(costs)}); declare it in the "
                            "model's costs or drop it from the cost specification")
    value = float(costs[name])
    if not math.isfinite(value) or value < 0:
        raise CostSpecError(f"model {model!r} cost {name!r} must be finite and >= 0, got {value}; fix the model's "
                            "declared costs (or the scanner's latency)")
    return value


def _number(text: str, where: str, allow_inf: bool = False, allow_negative: bool = False) -> float:
    """``text`` as a cost, weight or budget limit; NaN, -inf, and (unless allowed) +inf or negatives raise."""
    try:
        value = float(text)
    except ValueError:
        raise CostSpecError(f"cost spec item {where!r}: {text!r} is not a number") from None
    if math.isnan(value) or (math.isinf(value) and not (allow_inf and value > 0)):
        raise CostSpecError(f"cost spec item {where!r}: {text!r} must be finite"
                            + (" or +inf" if allow_inf else ""))
    if value < 0 and not allow_negative:
        raise CostSpecError(f"cost spec item {where!r}: {text!r} is negative; costs and weights must be >= 0 "
                            "(a negative cost would favour a model the more it costs)")
    return value


def parse_budgets(spec: str | Mapping[str, float] | Sequence[Budget] | None) -> tuple[Budget, ...]:
    """Budgets from ``"gpu_memory_gb<=16,latency_s<60"``, a {name: max} dict (<=) or Budget objects."""
    if spec is None:
        return ()
    if isinstance(spec, str):
        return tuple(_parse_budget(item) for item in _items(spec))
    if isinstance(spec, Mapping):
        return tuple(Budget(str(name), "<=", _number(str(limit), f"{name}<={limit}", allow_negative=True))
                     for name, limit in spec.items())
    return tuple(b if isinstance(b, Budget) else _parse_budget(str(b)) for b in spec)


def _parse_budget(item: str) -> Budget:
    match = _BUDGET.match(item)
    if not match:
        raise CostSpecError(f"budget {item!r} is not of the form NAME<=VALUE (also <, >=, >), e.g. gpu_memory_gb<=16")
    name, op, value = match.groups()
    return Budget(name, op, _number(value, item, allow_negative=True))


def _items(spec: str) -> list[str]:
    items = [item.strip() for item in spec.split(",")]
    if not spec.strip() or any(not item for item in items):
        raise CostSpecError(f"cost spec {spec!r} has an empty item; separate items with single commas, "
                            "e.g. latency_s=0.01,gpu_memory_gb<=16")
    return items


def parse_cost_spec(spec: str) -> tuple[dict[tuple[str, ...], float], tuple[Budget, ...]]:
    """Split ``"a=0.1,a*b=0.01,b<=16"`` into weights {("a",): 0.1, ("a", "b"): 0.01} and budgets (b<=16).

    Weight values may be +inf (meaningful for explicit per-model costs, see resolve_costs).
    """
    weights: dict[tuple[str, ...], float] = {}
    budgets: list[Budget] = []
    for item in _items(spec):
        if _BUDGET.match(item):
            budgets.append(_parse_budget(item))
            continue
        match = _WEIGHT.match(item)
        if not match:
            raise CostSpecError(f"cost spec item {item!r} is neither NAME=VALUE, NAME*NAME=VALUE nor a budget "
                                "NAME<=VALUE")
        key = tuple(part.strip() for part in match.group(1).split("*"))
        if key in weights:
            raise CostSpecError(f"cost spec names {'*'.join(key)!r} twice")
        weights[key] = _number(match.group(2), item, allow_inf=True)
    return weights, tuple(budgets)


def cost_vector(model_costs: Mapping[str, Mapping[str, float]], weights: Mapping[str, float] | None = None,
                budgets: str | Mapping[str, float] | Sequence[Budget] | None = None,
                products: Mapping[tuple[str, ...], float] | None = None,
                models: Sequence[str] | None = None) -> np.ndarray:
    """sum_d lambda_d cost_d + sum_p lambda_p prod(cost in p), +inf past a budget, for ``models`` (default: all).

    ``weights`` keys are cost names or "a*b" products; ``products`` takes product tuples directly.
    """
    combined: dict[tuple[str, ...], float] = {}
    for name, weight in (weights or {}).items():
        combined[tuple(part.strip() for part in str(name).split("*"))] = _number(str(weight), f"{name}={weight}")
    for names, weight in (products or {}).items():
        combined[tuple(names)] = _number(str(weight), f"{'*'.join(names)}={weight}")
    model_list = list(model_costs) if models is None else list(models)
    return CostModel(combined, parse_budgets(budgets)).vector(model_costs, model_list)


def explicit_cost_vector(costs: Mapping[str, float] | Sequence[float] | np.ndarray, models: Sequence[str],
                         default: float | None = None) -> np.ndarray:
    """A per-model vector from {model: cost} (models left out cost ``default``; None = all required) or a sequence."""
    if isinstance(costs, Mapping):
        unknown = sorted(set(costs) - set(models))
        if unknown:
            raise CostSpecError(f"costs name unknown models {unknown}; the models are {list(models)}")
        missing = [m for m in models if m not in costs]
        if missing and default is None:
            raise CostSpecError(f"costs are missing for models {missing}")
        values = [costs.get(m, default) for m in models]
    else:
        values = list(np.asarray(costs, dtype=np.float64).reshape(-1))
        if len(values) != len(models):
            raise CostSpecError(f"a cost vector needs {len(models)} entries (models {list(models)}), got {len(values)}")
    return np.array([_number(str(v), f"{m}={v}", allow_inf=True) for m, v in zip(models, values)])


def resolve_costs(costs: str | Mapping[str, float] | Sequence[float] | np.ndarray | None,
                  models: Sequence[str], model_costs: Mapping[str, Mapping[str, float]] | None = None,
                  budgets: str | Mapping[str, float] | Sequence[Budget] | None = None) -> np.ndarray:
    """One cost vector for ``models`` from whatever a caller has.

    - None: zeros (pure quality); a sequence or array: explicit, in model order;
    - a mapping or spec string whose keys are all model names: explicit per-model costs (others 0);
    - a mapping or spec string whose keys are cost names (or products): weights on ``model_costs``.
    Budgets (argument, or inside the spec string) then set +inf where a model breaks them.
    """
    model_costs = model_costs or {}
    extra_budgets: tuple[Budget, ...] = ()
    if isinstance(costs, str):
        weights, extra_budgets = parse_cost_spec(costs)
        costs = None if not weights else weights
    if costs is None:
        vector = np.zeros(len(models))
    elif isinstance(costs, Mapping):
        keys = [k if isinstance(k, tuple) else tuple(part.strip() for part in str(k).split("*")) for k in costs]
        values = list(costs.values())
        if all(len(k) == 1 and k[0] in models for k in keys):
            vector = explicit_cost_vector({k[0]: v for k, v in zip(keys, values)}, models, default=0.0)
        elif not any(len(k) == 1 and k[0] in models for k in keys):
            vector = CostModel({k: _number(str(v), f"{'*'.join(k)}={v}") for k, v in zip(keys, values)}).vector(
                model_costs, models)
        else:
            raise CostSpecError(f"costs mix model names and cost names: {['*'.join(k) for k in keys]}; give either "
                                f"per-model costs (models: {list(models)}) or weights of named costs")
    else:
        vector = explicit_cost_vector(costs, models)
    all_budgets = parse_budgets(budgets) + extra_budgets
    if all_budgets:
        vector = np.where(np.isinf(CostModel({}, all_budgets).vector(model_costs, models)), np.inf, vector)
    return vector
