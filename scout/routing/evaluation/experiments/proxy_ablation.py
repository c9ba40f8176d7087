"""Proxy ablation (paper appendix, "Weighted proxy results"): SCOUT's weighted partition-function proxy against
the ground-truth z, equal weights and the one-hot best-weighted proxy (ScoutRouter's ``z_mode`` setting).

Per seed, SCOUT is fitted once per mode on the same split (p-hat and its CV statistics are shared, see
routers/scout.py) and its regret averaged over C is recorded. Only C depends on z-hat: in C0 and
C ∩ {c_inv = ∞} z-hat adds the same offset to every viewpoint-dependent utility, so the choice cannot
change. Over seeds, one-sided paired t-tests per metric both ways (improvement: weighted has lower regret;
deterioration: higher) at alpha = 0.05 give the appendix table and its counts row.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.summary import group_rows
from scout.routing.evaluation.protocol import RouterFactory, fit_on
from scout.routing.evaluation.scanner_option import ScannerOption, default_scanner
from scout.routing.evaluation.splits import SplitSpec
from scout.routing.evaluation.stats import paired_one_sided
from scout.routing.routers.scout import Z_MODES

OURS = "weighted"
ALTERNATIVES = tuple(m for m in Z_MODES if m != OURS)  # true, equal, onehot
ALPHA = 0.05


def proxy_ablation_seed(data: RoutingData, seed: int, factory: RouterFactory, split: SplitSpec = "reference",
                        scanner: str | float | ScannerOption | None = None, modes: Sequence[str] = Z_MODES,
                        subspaces: Sequence[str] = ("c",)) -> list[dict[str, Any]]:
    """Rows {analysis, metric, seed, router, z_mode, subspace, regret, baseline_regret}, one per mode and subspace."""
    unknown = sorted(set(modes) - set(Z_MODES))
    if unknown:
        raise InvalidInputError(f"unknown z modes {unknown}; ScoutRouter's z_mode takes {list(Z_MODES)}")
    scanner = default_scanner(data.kinds) if scanner is None else scanner
    rows = []
    for mode in modes:
        fit = fit_on(data, partial(factory, z_mode=mode), "scout", seed, split, scanner)
        for name in subspaces:
            res = fit.subspace(name)
            rows.append({"analysis": "proxy_ablation", "metric": data.metric, "seed": int(seed), "router": "scout",
                         "z_mode": mode, "subspace": name, "regret": res.regret,
                         "baseline_regret": res.baseline_regret})
    return rows


def _p(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def proxy_ablation_tests(rows: Iterable[Mapping[str, Any]], alpha: float = ALPHA) -> list[dict[str, Any]]:
    """Per (metric, subspace, alternative): paired one-sided t-tests of the weighted proxy's per-seed regret
    against the alternative's on the same seeds (scipy ttest_rel): p_improvement (weighted lower),
    p_deterioration (weighted higher), and whether each is significant at ``alpha``.

    Fewer than two common seeds, or identical regrets on every seed, give p-values of None (not significant).
    """
    by_mode = group_rows(rows, ("metric", "subspace", "z_mode"))
    out = []
    for (metric, subspace, mode), members in by_mode.items():
        if mode == OURS:
            continue
        ours = {r["seed"]: r["regret"] for r in by_mode.get((metric, subspace, OURS), [])}
        theirs = {r["seed"]: r["regret"] for r in members}
        seeds = sorted(set(ours) & set(theirs))
        if set(ours) != set(theirs):
            raise InvalidInputError(f"metric {metric!r} {subspace}: z_mode {mode!r} has seeds {sorted(theirs)} but "
                                    f"{OURS!r} has {sorted(ours)}; a paired test needs both on the same seeds")
        a, b = np.array([ours[s] for s in seeds]), np.array([theirs[s] for s in seeds])
        if len(seeds) >= 2 and not np.array_equal(a, b):
            test = paired_one_sided(a, b)
            p_imp, p_det = _p(test.improve), _p(test.deteriorate)
        else:
            p_imp = p_det = None
        out.append({"metric": metric, "subspace": subspace, "alternative": mode, "n_seeds": len(seeds),
                    "regret_weighted": float(a.mean()) if seeds else None,
                    "regret_alternative": float(b.mean()) if seeds else None,
                    "p_improvement": p_imp, "p_deterioration": p_det,
                    "improved": p_imp is not None and p_imp < alpha,
                    "deteriorated": p_det is not None and p_det < alpha})
    return out


def proxy_ablation_counts(tests: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The appendix table's last rows: per (subspace, alternative), # improvements and # deteriorations out of
    the metrics tested."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for t in tests:
        groups.setdefault((t["subspace"], t["alternative"]), []).append(t)
    return [{"subspace": subspace, "alternative": alternative, "metrics": len(members),
             "improvements": sum(bool(t["improved"]) for t in members),
             "deteriorations": sum(bool(t["deteriorated"]) for t in members)}
            for (subspace, alternative), members in groups.items()]
