"""Policy learned (paper appendix, Figs. categories / viewpoints): how often each model is chosen against how
often it is truly best, by object category and by elevation band, per router and cost subspace.

In C0 a choice is one model per test row. Over a grid subspace (C, with the scanner's costs) each row
contributes the fraction of the grid's cost vectors under which each model is chosen (regret.py
grid_choice_shares), so the counts are expected counts over the grid and still add up to the rows.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.protocol import RouterFactory, SplitFit, fit_on
from scout.routing.evaluation.regret import grid_choice_shares
from scout.routing.evaluation.scanner_option import ScannerOption, default_scanner
from scout.routing.evaluation.splits import SplitSpec
from scout.routing.evaluation.stats import elevation_band

GROUPINGS = ("all", "category", "elevation_band")
POLICY_SUBSPACES = ("c0", "c")


def group_labels(data: RoutingData, rows: np.ndarray, grouping: str) -> np.ndarray:
    """Per row its group under ``grouping``: 'all', its category ('Unknown' if none) or elevation band."""
    if grouping == "all":
        return np.full(len(rows), "all", dtype=object)
    if grouping == "category":
        if data.categories is None:
            return np.full(len(rows), "Unknown", dtype=object)
        return np.array([str(c) if c not in (None, "") else "Unknown" for c in data.categories[rows]], dtype=object)
    if grouping == "elevation_band":
        if data.elevations is None:
            return np.full(len(rows), "unknown", dtype=object)
        return elevation_band(np.asarray(data.elevations)[rows]).astype(object)
    raise InvalidInputError(f"unknown policy grouping {grouping!r}; use one of {GROUPINGS}")


def _policy_rows(fit: SplitFit, data: RoutingData, subspace: str, groupings: Sequence[str]) -> list[dict[str, Any]]:
    grid = fit.grid(subspace)
    chosen, best = grid_choice_shares(fit.u_hat, grid), grid_choice_shares(fit.u_test, grid)
    models = [fit.names[c] for c in grid.columns]
    rows = []
    for grouping in groupings:
        labels = group_labels(data, fit.split.test, grouping)
        for group in sorted(set(labels.tolist())):
            mask = labels == group
            c, b = chosen[mask].sum(axis=0), best[mask].sum(axis=0)
            rows += [{"analysis": "policy", "metric": data.metric, "seed": fit.seed, "router": fit.router_name,
                      "subspace": subspace, "grouping": grouping, "group": group, "model": m,
                      "chosen": float(c[j]), "best": float(b[j]), "rows": int(mask.sum())}
                     for j, m in enumerate(models)]
    return rows


def policy_seed(data: RoutingData, seed: int, factory: RouterFactory, routers: Sequence[str],
                subspaces: Sequence[str] = POLICY_SUBSPACES, groupings: Sequence[str] = GROUPINGS,
                split: SplitSpec = "reference",
                scanner: str | float | ScannerOption | None = None) -> list[dict[str, Any]]:
    """Rows {analysis, metric, seed, router, subspace, grouping, group, model, chosen, best, rows}: per group, the
    (expected) number of test rows on which the router chose ``model`` and on which it was truly best.
    Routers that take no costs are measured on C0 only."""
    scanner = default_scanner(data.kinds) if scanner is None else scanner
    rows = []
    for name in routers:
        fit = fit_on(data, factory, name, seed, split, scanner)
        for subspace in subspaces:
            if subspace == "c0" or fit.cost_aware:
                rows += _policy_rows(fit, data, subspace, groupings)
    return rows


def policy_summary(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (metric, router, subspace, grouping, group, model), summed over seeds: chosen and best counts, rows,
    and their shares (chosen_share, best_share = count / rows)."""
    totals: dict[tuple, dict[str, Any]] = {}
    seen: set[tuple] = set()
    keys = ("metric", "router", "subspace", "grouping", "group", "model")
    for r in rows:
        key = tuple(r.get(k) for k in keys)
        if key + (r["seed"],) in seen:
            raise InvalidInputError(f"policy rows repeat seed {r['seed']} for {dict(zip(keys, key))}; summarise one "
                                    "run at a time")
        seen.add(key + (r["seed"],))
        t = totals.setdefault(key, {**dict(zip(keys, key)), "n_seeds": 0, "chosen": 0.0, "best": 0.0, "rows": 0})
        t["n_seeds"] += 1
        t["chosen"] += r["chosen"]
        t["best"] += r["best"]
        t["rows"] += r["rows"]
    return [{**t, "chosen_share": t["chosen"] / t["rows"] if t["rows"] else None,
             "best_share": t["best"] / t["rows"] if t["rows"] else None} for t in totals.values()]
