"""Scalability (paper Fig. "number of fixed"): regret as 0 … K view-invariant configurations are added.

Decoupled routers (scout, and the regression baselines) are trained once on the viewpoint-dependent
models and get the K scanners at inference (Router.with_view_invariant), as a robot would add them;
coupled routers (scout-nodc, zooter) have the K columns in their softmax and are retrained for each K.
Regret is measured over the viewpoint-dependent models (C0 and C ∩ {c_inv = ∞}) and, for K ≤
MAX_SCANNERS_ON_C, over C with every scanner (its exact grid average costs O(k²) per row). The scanners'
raw scores follow scout-model-routing/scout scripts/many_scanners: i/K, i = 0…K−1 (1 − i/K for
higher-better metrics), so the first is perfect; ``scanner_scores="perfect"`` makes all K perfect.
By construction a decoupled router's regret over the dependent models does not move with K.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import VIEW_INVARIANT, to_utility
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.summary import regret_summary
from scout.routing.evaluation.protocol import RouterFactory, SplitFit, fit_on, is_decoupled
from scout.routing.evaluation.splits import SplitSpec
from scout.routing.view_invariant import FixedScore, perfect_score

NUM_SCANNERS = (0, 10, 20, 50, 100, 200, 500, 1000)  # the reference's list, plus the K = 0 start
SCALABILITY_ROUTERS = ("scout", "scout-nodc", "zooter")
DEPENDENT_SUBSPACES = ("c0", "c_dep")
MAX_SCANNERS_ON_C = 100
SCANNER_SCORES = ("graded", "perfect")


def invariant_scores(n_rows: int, n_invariant: int, higher_is_better: bool, scores: str = "graded") -> np.ndarray:
    """n_rows × K raw scanner scores: i/K (1 − i/K if higher-better), or all perfect; identical on every row."""
    if n_invariant < 0:
        raise InvalidInputError(f"the number of view-invariant columns must be ≥ 0, got {n_invariant}")
    if scores not in SCANNER_SCORES:
        raise InvalidInputError(f"scanner scores must be one of {SCANNER_SCORES}, got {scores!r}")
    if scores == "perfect":
        return np.full((n_rows, n_invariant), perfect_score(higher_is_better))
    values = np.arange(n_invariant) / max(n_invariant, 1)
    return np.tile(1.0 - values if higher_is_better else values, (n_rows, 1))


def scanner_counts(max_scanners: int) -> tuple[int, ...]:
    """The reference's K values up to ``max_scanners``, which is always included (the CLI's --max-scanners)."""
    if max_scanners < 0:
        raise InvalidInputError(f"--max-scanners must be ≥ 0, got {max_scanners}")
    return tuple(sorted({k for k in NUM_SCANNERS if k <= max_scanners} | {int(max_scanners)}))


def default_subspaces(counts: Sequence[int]) -> tuple[str, ...]:
    """C0 and C ∩ {c_inv = ∞} always, C too when every K is small enough for its exact average."""
    return DEPENDENT_SUBSPACES + (("c",) if max(counts) <= MAX_SCANNERS_ON_C else ())


def _with_scanners(data: RoutingData, k: int, scores: str) -> RoutingData:
    """The data with K scanner columns appended."""
    extra = invariant_scores(len(data.S), k, data.higher_is_better, scores)
    return replace(data, S=np.hstack([data.S, extra]), kinds=data.kinds + (VIEW_INVARIANT,) * k,
                   names=data.names + tuple(f"scanner{i}" for i in range(k)))


def _added_at_inference(fit: SplitFit, data: RoutingData) -> SplitFit:
    """A fit on the dependent models given data's scanner columns at inference, without retraining."""
    router = fit.router
    n_dep = len(fit.names)
    for j in range(n_dep, len(data.names)):
        router = router.with_view_invariant(data.names[j], FixedScore(float(data.S[0, j])))
    u = to_utility(data.S, data.higher_is_better)
    u_hat = router.predict_utilities(data.X[fit.split.test])
    return replace(fit, router=router, u=u, u_hat=u_hat, kinds=data.kinds, names=data.names)


def scalability_seed(data: RoutingData, seed: int, factory: RouterFactory,
                     routers: Sequence[str] = SCALABILITY_ROUTERS, counts: Sequence[int] = NUM_SCANNERS,
                     subspaces: Sequence[str] | None = None, scanner_scores: str = "graded",
                     split: SplitSpec = "reference") -> list[dict[str, Any]]:
    """Rows {analysis, metric, seed, router, n_invariant, subspace, regret, baseline_regret, retrained}.

    The data's own view-invariant columns are left out: the experiment adds its K configurations itself.
    Routers that take no costs (zooter) are measured on C0 only, and C starts at K = 1 (it needs a scanner).
    """
    counts = sorted({int(k) for k in counts})
    if not counts or counts[0] < 0:
        raise InvalidInputError(f"scanner counts must be a non-empty list of K ≥ 0, got {counts}")
    subspaces = tuple(default_subspaces(counts) if subspaces is None else subspaces)
    if "c" in subspaces and counts[-1] > MAX_SCANNERS_ON_C:
        raise InvalidInputError(f"subspace 'c' with K = {counts[-1]} scanners: its exact average over 10^(4+K) cost "
                                f"vectors costs O(K²) per row; keep K ≤ {MAX_SCANNERS_ON_C} for 'c' or measure "
                                f"{DEPENDENT_SUBSPACES} only")
    dep = data.dependent_only()
    once = {name: fit_on(dep, factory, name, seed, split, scanner="none")
            for name in routers if is_decoupled(factory(name))}
    rows = []
    for k in counts:  # K outermost: zooter then reuses the network scout-nodc has just trained (memo.py)
        data_k = _with_scanners(dep, k, scanner_scores)
        for name in routers:
            fit = (_added_at_inference(once[name], data_k) if name in once
                   else fit_on(data_k, factory, name, seed, split, scanner="none"))
            for sub in subspaces:
                if sub == "c" and k == 0:
                    continue  # C needs a view-invariant option
                if sub != "c0" and not fit.cost_aware:
                    continue
                res = fit.subspace(sub)
                rows.append({"analysis": "scalability", "metric": data.metric, "seed": int(seed), "router": name,
                             "n_invariant": k, "subspace": sub, "regret": res.regret,
                             "baseline_regret": res.baseline_regret, "retrained": name not in once})
    return rows


def scalability_summary(rows: Iterable[Mapping[str, Any]], convention: str = "ycb") -> list[dict[str, Any]]:
    """Per (metric, router, subspace, n_invariant): mean ± SE over seeds, raw and normalised (summary.py)."""
    return regret_summary(rows, ("metric", "router", "subspace", "n_invariant", "retrained"), convention)
