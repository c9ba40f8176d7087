"""Regret of a router under one cost vector, and its exact average over a product grid of cost vectors.

regret_i(c) = max_j(u_ij − c_j) − (u_iĵ − c_ĵ) with ĵ = argmax_j(û_ij − c_j), ties to the first index
as numpy's argmax (REFERENCE.md §9b `regret_given_cost_vectorized_fixed`).

The grid average is computed in closed form instead of enumerating the 10^5 (C) or 1.6·10^5 (C_dep)
cost vectors: for each column j and grid value g of c_j, column j is the first argmax of (s − c) iff
every earlier column l has s_l − c_l < s_j − g and every later one has s_l − c_l ≤ s_j − g, so the
number of grid vectors where (j, g) wins is a product of per-column counts. Weighting (u_j − g) by
these counts under s = u gives E[max_j(u − c)], under s = û gives E[u_ĵ − c_ĵ]. Comparisons use the
same float differences as the enumeration, so the result equals it up to summation rounding.
Hand-written for speed: one sort of the row's grid entries and k cumulative sums, vectorised over rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.grids import CostGrid

_CHUNK_ROWS = 4096


@dataclass(frozen=True)
class RegretSummary:
    """Mean regret of the router and of always choosing each column (the paper's MP-<model> rows)."""

    router: float
    per_model: np.ndarray
    columns: tuple[int, ...]


def check_utilities(u: np.ndarray, u_hat: np.ndarray,
                    columns: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Validate true and predicted utility matrices (same n×k shape) and return `columns` of them as
    float64: true utilities finite, predictions finite or −inf (the router rules that model out).
    Columns not evaluated may hold anything, e.g. RouterDC's −inf view-invariant columns."""
    u = np.asarray(u, dtype=np.float64)
    u_hat = np.asarray(u_hat, dtype=np.float64)
    if u.ndim != 2 or u.shape != u_hat.shape:
        raise InvalidInputError(f"true utilities {u.shape} and predictions {u_hat.shape} must be the same n×k "
                                f"matrix; predict one utility per test row and model column")
    cols = list(range(u.shape[1])) if columns is None else list(columns)
    if not cols or min(cols) < 0 or max(cols) >= u.shape[1]:
        raise InvalidInputError(f"columns {cols} do not index the {u.shape[1]} utility columns")
    u, u_hat = u[:, cols], u_hat[:, cols]
    problems = (("true utilities", ~np.isfinite(u)), ("predicted utilities", np.isnan(u_hat) | (u_hat == np.inf)))
    for name, bad in problems:
        if bad.any():
            raise InvalidInputError(f"{name} contain NaN or inf at (row, evaluated column) "
                                    f"{np.argwhere(bad)[:5].tolist()}; fix the scores or the router before evaluating")
    return u, u_hat


def regret_at_cost(u: np.ndarray, u_hat: np.ndarray, costs: np.ndarray | Sequence[float]) -> RegretSummary:
    """Regret under one cost vector (+inf allowed: that model is infeasible)."""
    costs = np.asarray(costs, dtype=np.float64)
    if costs.ndim != 1 or costs.shape[0] != np.shape(u)[-1] or np.isnan(costs).any():
        raise InvalidInputError(f"cost vector {costs.tolist()} must have one non-NaN entry per column "
                                f"({np.shape(u)[-1]})")
    return grid_regret(u, u_hat, CostGrid("cost", tuple(range(len(costs))), tuple(costs[:, None])))


def _flat_grid(values: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All grid entries in one row: their values, their column, and where each column starts."""
    arrays = [np.asarray(v, dtype=np.float64) for v in values]
    sizes = np.array([len(v) for v in arrays])
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    return np.concatenate(arrays), np.repeat(np.arange(len(arrays)), sizes), starts


def _tie_counts(ds: np.ndarray, cs: np.ndarray, k: int, sizes: np.ndarray | None = None) -> np.ndarray:
    """Winning-vector counts for sorted rows that contain ties: cumulative per-column counts taken at
    the first entry of each tie group (strictly below) or past its last one (at or below). With
    ``sizes``, each factor is divided by its column's size (a fraction, for grids too large to count)."""
    n, n_entries = ds.shape
    pos = np.arange(n_entries)
    differs = ds[:, 1:] != ds[:, :-1]
    edge = np.ones((n, 1), dtype=bool)
    first = np.maximum.accumulate(np.where(np.hstack([edge, differs]), pos, 0), axis=1)
    after = np.minimum.accumulate(np.where(np.hstack([differs, edge]), pos + 1, n_entries)[:, ::-1], axis=1)[:, ::-1]
    counts = np.ones((n, n_entries), dtype=np.int64 if sizes is None else np.float64)
    cum = np.zeros((n, n_entries + 1), dtype=np.int64)
    for l in range(k):
        is_l = cs == l
        np.cumsum(is_l, axis=1, out=cum[:, 1:])
        factor = np.where(cs > l, np.take_along_axis(cum, first, axis=1), np.take_along_axis(cum, after, axis=1))
        if sizes is None:
            counts *= np.where(is_l, 1, factor)
        else:
            counts *= np.where(is_l, 1.0, factor) / sizes[l]
    return counts


# Grids with more cost vectors than this (many columns) would overflow int64 counts; their weights are
# products of per-column fractions instead, equal to count / total up to float rounding.
_EXACT_COUNT_LIMIT = 2.0 ** 62


def _sorted_argmax_weights(d: np.ndarray, col: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, grid entries sorted by d = s_col − value, and the fraction of grid vectors in which each
    sorted entry (its column j at its value) is the first argmax.

    Entry e of column j wins iff every other column l has its cost at an entry strictly below e
    (l < j) or at or below e (l > j), so its count is a product over l of per-column counts. Without
    ties both are the number of column-l entries sorted before e (an exclusive cumulative sum); rows
    with ties take the tie-group path. Hand-written for speed: one sort per row, k cumulative sums.
    """
    k = len(sizes)
    total = float(np.prod(sizes.astype(np.float64)))
    order = np.argsort(d, axis=1)
    ds = np.take_along_axis(d, order, axis=1)
    cs = col[order]
    tied = (ds[:, 1:] == ds[:, :-1]).any(axis=1)
    if total >= _EXACT_COUNT_LIMIT:
        weights = np.ones(d.shape)
        for l in range(k):
            is_l = cs == l
            weights *= np.where(is_l, 1.0, np.cumsum(is_l, axis=1) - is_l) / sizes[l]
        if tied.any():
            weights[tied] = _tie_counts(ds[tied], cs[tied], k, sizes.astype(np.float64))
        return order, weights
    dtype = np.int32 if total < 2 ** 31 else np.int64  # int32 cumulative sums are several times faster
    counts = np.ones(d.shape, dtype=dtype)
    for l in range(k):
        is_l = cs == l
        counts *= np.where(is_l, dtype(1), np.cumsum(is_l, axis=1, dtype=dtype) - is_l)
    if tied.any():
        counts[tied] = _tie_counts(ds[tied], cs[tied], k)
    return order, counts / total


def _expected(weights: np.ndarray, net: np.ndarray) -> np.ndarray:
    """Per row Σ_e w_e·net_e, skipping zero weights so that 0·(−inf) stays out."""
    with np.errstate(invalid="ignore"):
        return np.where(weights > 0, weights * net, 0.0).sum(axis=1)


def grid_regret_rows(u: np.ndarray, u_hat: np.ndarray, grid: CostGrid) -> tuple[np.ndarray, np.ndarray]:
    """Per row: the router's regret averaged over the grid, and each grid column's always-choose regret."""
    u, u_hat = check_utilities(u, u_hat, grid.columns)
    if any(np.isnan(v).any() or (np.asarray(v) == -np.inf).any() for v in grid.values):
        raise InvalidInputError(f"grid {grid.name!r} has NaN or −inf costs; costs are finite or +inf (infeasible)")
    if grid.size == 1:  # one cost vector (C0): the direct formula is faster than the closed form
        costs = np.array([v[0] for v in grid.values], dtype=np.float64)
        net = u - costs
        best = net.max(axis=1)
        return best - net[np.arange(len(net)), np.argmax(u_hat - costs, axis=1)], best[:, None] - net
    g, col, starts = _flat_grid(grid.values)
    sizes = np.array([len(v) for v in grid.values])
    router, per_model = [], []
    for start in range(0, len(u), _CHUNK_ROWS):
        uc, hc = u[start:start + _CHUNK_ROWS], u_hat[start:start + _CHUNK_ROWS]
        net = uc[:, col] - g[None, :]  # the same float differences an enumeration compares
        order, w = _sorted_argmax_weights(net, col, sizes)
        best = _expected(w, np.take_along_axis(net, order, axis=1))
        order, w = _sorted_argmax_weights(hc[:, col] - g[None, :], col, sizes)
        chosen = _expected(w, np.take_along_axis(net, order, axis=1))
        router.append(best - chosen)
        per_model.append(best[:, None] - np.add.reduceat(net, starts, axis=1) / sizes)
    return np.concatenate(router), np.concatenate(per_model)


def grid_regret(u: np.ndarray, u_hat: np.ndarray, grid: CostGrid) -> RegretSummary:
    """Mean regret over the test rows and every cost vector of the product grid (exact, no enumeration)."""
    router, per_model = grid_regret_rows(u, u_hat, grid)
    return RegretSummary(float(router.mean()), per_model.mean(axis=0), grid.columns)


def grid_choice_shares(u_hat: np.ndarray, grid: CostGrid) -> np.ndarray:
    """Per row and grid column, the fraction of the grid's cost vectors under which argmax_j(û_ij − c_j) picks
    that column (ties to the first); rows sum to 1. A one-vector grid (C0) gives one-hot rows."""
    _, u_hat = check_utilities(np.zeros_like(np.asarray(u_hat, dtype=np.float64)), u_hat, grid.columns)
    k = len(grid.columns)
    if grid.size == 1:
        costs = np.array([v[0] for v in grid.values], dtype=np.float64)
        return np.eye(k)[np.argmax(u_hat - costs, axis=1)]
    g, col, _ = _flat_grid(grid.values)
    sizes = np.array([len(v) for v in grid.values])
    shares = []
    for start in range(0, len(u_hat), _CHUNK_ROWS):
        order, w = _sorted_argmax_weights(u_hat[start:start + _CHUNK_ROWS, col] - g[None, :], col, sizes)
        cs = col[order]
        shares.append(np.stack([np.where(cs == j, w, 0.0).sum(axis=1) for j in range(k)], axis=1))
    return np.concatenate(shares) if shares else np.zeros((0, k))
