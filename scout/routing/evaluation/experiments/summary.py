"""Per-group mean ± standard error of per-seed regret rows, raw and as a share of the input-agnostic regret."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.stats import SE_DDOF


def group_rows(rows: Iterable[Mapping[str, Any]], by: Sequence[str]) -> dict[tuple, list[Mapping[str, Any]]]:
    """Rows keyed by the values of ``by`` (missing keys count as None), in first-seen order; a seed twice in one
    group (rows of two runs mixed) is refused."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row.get(k) for k in by), []).append(row)
    for key, members in groups.items():
        seeds = [r.get("seed") for r in members]
        if len(set(seeds)) != len(seeds):
            raise InvalidInputError(f"group {dict(zip(by, key))} has seeds {sorted(s for s in seeds)} with repeats; "
                                    "summarise the rows of one run at a time")
    return groups


def _json(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def regret_summary(rows: Iterable[Mapping[str, Any]], by: Sequence[str], convention: str = "ycb") -> list[dict]:
    """Per group: n_seeds, regret_mean ± regret_se, baseline_mean, and normalized_mean ± normalized_se (regret as
    a share of the input-agnostic router's mean regret, the paper's tables; None when that mean is 0).

    ``convention`` picks the SE: 'ycb' (ddof 0) or 'gso' (ddof 1, None for one seed), as the reference
    notebooks do (stats.py).
    """
    if convention not in SE_DDOF:
        raise InvalidInputError(f"unknown SE convention {convention!r}; use one of {sorted(SE_DDOF)}")
    out = []
    for key, members in group_rows(rows, by).items():
        regret = np.array([r["regret"] for r in members], dtype=np.float64)
        baseline = float(np.mean([r["baseline_regret"] for r in members]))
        ddof = SE_DDOF[convention]
        mean = float(regret.mean())
        se = float(regret.std(ddof=ddof) / np.sqrt(len(regret))) if len(regret) > ddof else float("nan")
        norm = baseline if baseline > 0 else float("nan")
        out.append({**dict(zip(by, key)), "n_seeds": len(members), "regret_mean": mean, "regret_se": _json(se),
                    "baseline_mean": baseline, "normalized_mean": _json(mean / norm),
                    "normalized_se": _json(se / norm)})
    return out
