"""One-dimensional cost families λ·c: λ sweeps, deferral curves and AIQ as the paper computes them.

Reference: scout-model-routing/scout utils/evaluations.py `latency_memory_exps` (the sweep) and
visualizations/visualize_deferral.ipynb (normalisation, frontier, areas), REFERENCE.md §9b; the
RouterBench variant follows withmartian/routerbench evaluation/AIQ.py (§9a).

The sweep is exact and fast: per row the choice argmax_j(û_j − λc_j) can only change where two lines
cross. For a crossing in (λ_{p−1}, λ_p] the float argmax is evaluated at p−1, p and p+1 (the points
rounding could blur, and the first point past them) and carried forward in between, where every pair
of lines is at least one λ step from crossing and the float comparisons are those of exact arithmetic;
the changes are accumulated with difference arrays instead of 10,000 λ × n argmaxes. Rows where
rounding could flip a comparison away from a crossing (near-equal parallel lines, or a λ step too
small for the cost gaps) fall back to the full per-λ argmax, so the choices equal the brute force.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.grids import dependent_columns, invariant_columns
from scout.routing.evaluation.regret import check_utilities

LATENCY = np.array([30.0, 10.0, 10.0, 0.5, 289.0])  # s: Hunyuan3D, InstantMesh, TRELLIS, TripoSR, scanner
MEMORY = np.array([6.0, 24.0, 16.0, 6.0])  # GB, the four image-to-3D models
LATENCY_MEMORY = LATENCY[:-1] * MEMORY  # GB·s: [180, 240, 160, 3]
FAMILIES = ("latency", "memory", "latency_memory")
_PAPER_COSTS = {"latency": LATENCY, "memory": MEMORY, "latency_memory": LATENCY_MEMORY}
_LAMBDA_MAX = {"latency": 0.3, "memory": 0.25, "latency_memory": 0.025}
_N_LAMBDAS = 10_000
_EPS = np.finfo(np.float64).eps


@dataclass(frozen=True)
class CostFamily:
    """λ·costs over `columns` (other columns are never chosen), swept over `lambdas` (ascending)."""

    name: str
    costs: np.ndarray
    columns: tuple[int, ...]
    lambdas: np.ndarray


@dataclass(frozen=True)
class Sweep:
    """Per λ the router's mean true utility and mean cost; per family column its mean utility and cost."""

    lambdas: np.ndarray
    router_utility: np.ndarray
    router_cost: np.ndarray
    model_utility: np.ndarray
    model_cost: np.ndarray


@dataclass(frozen=True)
class Frontier:
    """A deferral frontier: strictly increasing utility against increasing cost."""

    cost: np.ndarray
    utility: np.ndarray


def paper_family(name: str, kinds: Sequence[object], costs: Sequence[float] | None = None) -> CostFamily:
    """The paper's family `name`: latency covers dependent + view-invariant columns, memory ones dependent only;
    `costs` (a pool's own vector) replaces the paper's, and the λ grid is scaled to it (lambda_max)."""
    if name not in FAMILIES:
        raise InvalidInputError(f"unknown cost family {name!r}; use one of {FAMILIES}")
    dep, inv = dependent_columns(kinds), invariant_columns(kinds)
    columns = dep + inv if name == "latency" else dep
    if name == "latency" and not inv:
        raise InvalidInputError("the latency family includes the scanner (289 s); pass scanner='perfect' or a "
                                "scanner score, or give costs for a family without it")
    vector = np.asarray(_PAPER_COSTS[name] if costs is None else costs, dtype=np.float64)
    if vector.shape != (len(columns),) or not np.isfinite(vector).all():
        raise InvalidInputError(f"family {name!r} needs {len(columns)} finite costs (columns {list(columns)}), "
                                f"got {vector.tolist()}; pass costs={{{name!r}: [...]}} for this model pool")
    return CostFamily(name, vector, tuple(columns), np.linspace(0, lambda_max(name, vector), _N_LAMBDAS))


def lambda_max(name: str, costs: np.ndarray) -> float:
    """The end of family `name`'s λ grid for these costs: the paper's, scaled by the paper's cost span over this
    vector's, so λ·(c_max − c_min) ends where the paper's does. The paper's grids fit its vectors (seconds, GB);
    on a pool whose costs span 0.04 GB (CPU models' measured RAM) the same grid never reaches a cheaper model and
    the curve is a single point, and AIQ would change with the units the costs are given in."""
    span = float(np.ptp(costs)) if len(costs) else 0.0
    if span <= 0:  # all costs equal: no trade-off to sweep; the paper's grid (AIQ is undefined there anyway)
        return _LAMBDA_MAX[name]
    return _LAMBDA_MAX[name] * float(np.ptp(_PAPER_COSTS[name])) / span


def _float_choice(u_hat: np.ndarray, costs: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
    """argmax_j(û_ij − λ·c_j) (first index on ties) for each row i and each λ of that row's `lambdas`
    (rows × points, or one shared 1-D grid); the reference's float ops, a loop over the few models."""
    lam = np.atleast_2d(lambdas)
    best = u_hat[:, 0, None] - costs[0] * lam
    choice = np.zeros(best.shape, dtype=np.int64)
    for j in range(1, len(costs)):
        net = u_hat[:, j, None] - costs[j] * lam
        better = net > best
        choice = np.where(better, j, choice)
        best = np.where(better, net, best)
    return choice


def _check_family(family: CostFamily) -> None:
    """Reject families with a cost per column missing or an unsorted λ grid."""
    lam = family.lambdas
    if len(family.costs) != len(family.columns) or not np.isfinite(family.costs).all():
        raise InvalidInputError(f"family {family.name!r}: {len(family.costs)} costs for columns "
                                f"{list(family.columns)}; give one finite cost per column")
    if lam.ndim != 1 or len(lam) == 0 or (len(lam) > 1 and not (np.diff(lam) > 0).all()):
        raise InvalidInputError(f"family {family.name!r}: lambdas must be a strictly increasing 1-D grid")


def _fragile_rows(u_hat: np.ndarray, costs: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
    """Rows where rounding could decide a comparison away from a crossing: they get the full argmax."""
    finite = np.where(np.isfinite(u_hat), np.abs(u_hat), 0.0)  # −inf lines compare exactly
    scale = finite.max(axis=1) + np.abs(lambdas).max() * np.abs(costs).max()
    tol = 16 * _EPS * scale
    step = np.diff(lambdas).min() if len(lambdas) > 1 else np.inf
    fragile = np.zeros(len(u_hat), dtype=bool)
    k = len(costs)
    for a in range(k):
        for b in range(a + 1, k):
            if costs[a] == costs[b]:
                with np.errstate(invalid="ignore"):
                    gap = np.abs(u_hat[:, a] - u_hat[:, b])
                fragile |= (gap > 0) & (gap <= tol)
            else:
                fragile |= abs(costs[a] - costs[b]) * step <= tol
    return fragile


def _evaluation_points(u_hat: np.ndarray, costs: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
    """Per row, sorted λ indices: 0 and, for each crossing in (λ_{p−1}, λ_p], the indices p−1, p, p+1
    (the points rounding could blur, and the first point after each; see module docstring)."""
    k = len(costs)
    points = [np.zeros((len(u_hat), 1), dtype=np.int64)]
    for a in range(k):
        for b in range(a + 1, k):
            if costs[a] == costs[b]:
                continue  # parallel lines never cross
            with np.errstate(invalid="ignore"):  # two −inf lines: NaN, sorted past the end
                crossing = (u_hat[:, a] - u_hat[:, b]) / (costs[a] - costs[b])
            p = np.searchsorted(lambdas, crossing)[:, None]
            points.append(p + np.arange(-1, 2)[None, :])
    return np.sort(np.clip(np.concatenate(points, axis=1), 0, len(lambdas) - 1), axis=1)


def _accumulate(u: np.ndarray, starts: np.ndarray, choices: np.ndarray, n_lambdas: int,
                k: int) -> tuple[np.ndarray, np.ndarray]:
    """Sum over rows of the chosen true utility, and the per-model counts, at every λ index.

    Each row adds the change of its choice at each evaluation point (difference arrays); the running
    sum is taken in long double so that 10,000 steps add no visible rounding.
    """
    chosen_u = np.take_along_axis(u, choices, axis=1)
    du = np.diff(chosen_u, axis=1, prepend=0.0)
    util = np.bincount(starts.ravel(), weights=du.ravel(), minlength=n_lambdas)
    enter = np.bincount((starts * k + choices).ravel(), minlength=n_lambdas * k)
    leave = np.bincount((starts[:, 1:] * k + choices[:, :-1]).ravel(), minlength=n_lambdas * k)
    counts = (enter - leave).reshape(n_lambdas, k)
    return np.cumsum(util.astype(np.longdouble)), np.cumsum(counts, axis=0)


def sweep_family(u: np.ndarray, u_hat: np.ndarray, family: CostFamily) -> Sweep:
    """For each λ: the router picks argmax(û − λc); record mean true utility u_ĵ and mean cost c_ĵ."""
    _check_family(family)
    uf, hf = check_utilities(u, u_hat, family.columns)
    costs, lam = family.costs, family.lambdas
    n, k, n_lam = len(uf), len(family.columns), len(lam)
    fragile = _fragile_rows(hf, costs, lam)
    util = np.zeros(n_lam, dtype=np.longdouble)
    counts = np.zeros((n_lam, k), dtype=np.int64)
    if (~fragile).any():
        hs, us = hf[~fragile], uf[~fragile]
        starts = _evaluation_points(hs, costs, lam)
        choices = _float_choice(hs, costs, lam[starts])
        util, counts = _accumulate(us, starts, choices, n_lam, k)
    for i in np.flatnonzero(fragile):
        pick = _float_choice(hf[i:i + 1], costs, lam)[0]
        util = util + uf[i, pick]
        counts = counts + (pick[:, None] == np.arange(k))
    router_utility = (util / n).astype(np.float64)
    router_cost = (counts @ costs) / n
    return Sweep(lam, router_utility, router_cost, uf.mean(axis=0), costs.copy())


def utility_bounds(u_test: np.ndarray, kinds: Sequence[object], family: CostFamily) -> tuple[float, float]:
    """Normalisation bounds on this seed's test set: mean row-min over dependent models, mean row-max over
    the family's columns (the oracle without cost). With a perfect scanner in the family the max is exactly
    the perfect score, which is the reference's `max = 0` for latency on DCD."""
    lo = float(u_test[:, list(dependent_columns(kinds))].min(axis=1).mean())
    hi = float(u_test[:, list(family.columns)].max(axis=1).mean())
    return lo, hi


def normalize(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(value − lo) / (hi − lo), the deferral curves' utility axis."""
    return (np.asarray(values, dtype=np.float64) - lo) / (hi - lo)


def pareto_frontier(cost: np.ndarray, utility: np.ndarray, last_cost: float | None = None) -> Frontier:
    """Dedupe equal costs keeping the max, sort, keep strictly increasing utility, extend right to `last_cost`."""
    xs, inverse = np.unique(np.asarray(cost, dtype=np.float64), return_inverse=True)
    ys = np.full(len(xs), -np.inf)
    np.maximum.at(ys, inverse, np.asarray(utility, dtype=np.float64))
    running = np.maximum.accumulate(ys)
    keep = ys > np.concatenate(([-np.inf], running[:-1]))
    fx, fy = xs[keep], ys[keep]
    if last_cost is not None and fx[-1] < last_cost:
        fx, fy = np.append(fx, last_cost), np.append(fy, fy[-1])
    return Frontier(fx, fy)


def _per_range(area: float, frontier: Frontier) -> float:
    """Area / the frontier's own cost range (the paper's per-router x-range); NaN for a single cost, as 0/0."""
    width = float(frontier.cost.max() - frontier.cost.min())
    return area / width if width > 0 else float("nan")


def aiq_step(frontier: Frontier) -> float:
    """The paper's AIQ: area under the frontier as a step function / the frontier's own cost range."""
    return _per_range(float(np.sum(frontier.utility[:-1] * np.diff(frontier.cost))), frontier)


def aiq_trapezoid(frontier: Frontier) -> float:
    """Area under the frontier by the trapezoid rule (linear mixing) / its own cost range (Zero router)."""
    return _per_range(float(np.trapezoid(frontier.utility, frontier.cost)), frontier)


def nondecreasing_hull(cost: np.ndarray, utility: np.ndarray) -> Frontier:
    """RouterBench's non-decreasing convex hull: the upper concave envelope of the points up to its peak."""
    xs, inverse = np.unique(np.asarray(cost, dtype=np.float64), return_inverse=True)
    ys = np.full(len(xs), -np.inf)
    np.maximum.at(ys, inverse, np.asarray(utility, dtype=np.float64))
    hull: list[int] = []
    for i in range(len(xs)):  # monotone chain, upper part
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (ys[b] - ys[a]) * (xs[i] - xs[a]) <= (ys[i] - ys[a]) * (xs[b] - xs[a]):
                hull.pop()
            else:
                break
        hull.append(i)
    hx, hy = xs[hull], ys[hull]
    peak = int(np.argmax(hy))
    return Frontier(hx[: peak + 1], hy[: peak + 1])


def aiq_routerbench(cost: np.ndarray, utility: np.ndarray, max_cost: float) -> float:
    """RouterBench's AIQ: hull extended flat to the common `max_cost`, trapezoid area / max_cost (c_min as 0);
    NaN (undefined) when every cost is 0, as a family of zero-cost models (all-CPU, 0 GB of GPU memory) has."""
    if max_cost <= 0:
        return float("nan")
    hull = nondecreasing_hull(cost, utility)
    x = np.append(hull.cost, max_cost)
    y = np.append(hull.utility, hull.utility[-1])
    return float(np.trapezoid(y, x)) / max_cost


@dataclass(frozen=True)
class DeferralCurve:
    """A router's normalised deferral curve for one family, its frontier and its AIQ three ways."""

    family: str
    cost: np.ndarray
    utility: np.ndarray
    model_cost: np.ndarray
    model_utility: np.ndarray
    frontier: Frontier
    aiq: float
    aiq_trapezoid: float
    aiq_routerbench: float


def deferral_curve(family: str, sweep: Sweep, lo: float, hi: float) -> DeferralCurve:
    """Normalise a sweep and measure it: the paper's step AIQ (frontier extended to the max single-model
    cost), the same frontier by trapezoid, and RouterBench's hull AIQ with that max cost as common max."""
    utility = normalize(sweep.router_utility, lo, hi)
    last_cost = float(sweep.model_cost.max())
    frontier = pareto_frontier(sweep.router_cost, utility, last_cost)
    return DeferralCurve(family, sweep.router_cost, utility, sweep.model_cost,
                         normalize(sweep.model_utility, lo, hi), frontier, aiq_step(frontier),
                         aiq_trapezoid(frontier), aiq_routerbench(sweep.router_cost, utility, last_cost))


def zero_router_aiq_routerbench(curve: DeferralCurve) -> float:
    """RouterBench's Zero router: the hull of the single models' (cost, normalised utility) points."""
    return aiq_routerbench(curve.model_cost, curve.model_utility, float(curve.model_cost.max()))
