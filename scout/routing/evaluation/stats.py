"""Statistics over seeds: mean ± standard error, normalisation by the input-agnostic router, paired
one-sided t-tests, and the policy analysis (how often each model is chosen vs truly best, per group).

Conventions of the reference notebooks (REFERENCE.md §9b): YCB tables and AIQ use
np.std(ddof=0)/sqrt(n); GSO tables use pandas .sem(), i.e. ddof=1. Both are exposed by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from scout.errors import InvalidInputError

SE_DDOF = {"ycb": 0, "gso": 1}  # which ddof each reference table uses


@dataclass(frozen=True)
class MeanSE:
    """A mean over seeds and its standard error."""

    mean: float
    se: float


@dataclass(frozen=True)
class PairedTest:
    """One-sided paired t-test p-values: `improve` for mean(a) < mean(b), `deteriorate` for the reverse."""

    improve: float
    deteriorate: float
    n: int


def _values(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    """A non-empty finite 1-D float array."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1 or len(arr) == 0 or not np.isfinite(arr).all():
        raise InvalidInputError(f"{what} must be a non-empty 1-D list of finite per-seed values")
    return arr


def mean_se(values: Sequence[float] | np.ndarray, ddof: int = 0) -> MeanSE:
    """Mean and std(ddof)/sqrt(n) (ddof=0: numpy's default, the reference's AIQ and YCB convention)."""
    arr = _values(values, "values")
    return MeanSE(float(arr.mean()), float(arr.std(ddof=ddof) / np.sqrt(len(arr))))


def normalized_by_baseline(values: Sequence[float] | np.ndarray, baseline: Sequence[float] | np.ndarray,
                           convention: str = "ycb") -> MeanSE:
    """Table entry: mean(values) / mean(baseline) ± SE(values) / mean(baseline).

    `baseline` are the input-agnostic (Mean) router's per-seed regrets; `convention` picks the SE:
    'ycb' (ddof=0) or 'gso' (ddof=1).
    """
    if convention not in SE_DDOF:
        raise InvalidInputError(f"unknown SE convention {convention!r}; use one of {sorted(SE_DDOF)}")
    base = float(_values(baseline, "baseline regrets").mean())
    if base == 0:
        raise InvalidInputError("the input-agnostic router's mean regret is 0; nothing to normalise by")
    raw = mean_se(values, SE_DDOF[convention])
    return MeanSE(raw.mean / base, raw.se / base)


def normalized_both(values: Sequence[float] | np.ndarray,
                    baseline: Sequence[float] | np.ndarray) -> dict[str, MeanSE]:
    """The table entry under both SE conventions, keyed 'ycb' and 'gso'."""
    return {c: normalized_by_baseline(values, baseline, c) for c in SE_DDOF}


def paired_one_sided(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> PairedTest:
    """Paired t-tests over seeds (scipy ttest_rel): does `a` have lower (improve) / higher regret than `b`?"""
    x, y = _values(a, "first sample"), _values(b, "second sample")
    if len(x) != len(y) or len(x) < 2:
        raise InvalidInputError(f"paired t-test needs two equal-length samples of ≥ 2 seeds, got {len(x)} "
                                f"and {len(y)}")
    less = stats.ttest_rel(x, y, alternative="less").pvalue
    greater = stats.ttest_rel(x, y, alternative="greater").pvalue
    return PairedTest(float(less), float(greater), len(x))


def count_significant(tests: Sequence[PairedTest], alpha: float = 0.05) -> tuple[int, int]:
    """(# improvements, # deteriorations) at level alpha, as in the paper's t-test table."""
    return (sum(t.improve < alpha for t in tests), sum(t.deteriorate < alpha for t in tests))


def elevation_band(elevations_deg: Sequence[float | None] | np.ndarray, high_from: float = 75.0) -> np.ndarray:
    """'high' for elevations ≥ high_from (the paper: 75°, 85°), 'low' below (35°, 45°, 60°), 'unknown' for
    NaN or None (imported views carry no angles)."""
    e = np.array([np.nan if v is None else v for v in np.asarray(elevations_deg, dtype=object).ravel()],
                 dtype=np.float64)
    return np.where(np.isnan(e), "unknown", np.where(e >= high_from, "high", "low"))


def policy_frequencies(chosen: Sequence[int] | np.ndarray, best: Sequence[int] | np.ndarray,
                       groups: Sequence[str] | np.ndarray, model_names: Sequence[str]) -> pd.DataFrame:
    """Per group and model: fraction of rows where the router chose it and where it was truly best."""
    chosen, best, groups = np.asarray(chosen), np.asarray(best), np.asarray(groups)
    if not (len(chosen) == len(best) == len(groups)):
        raise InvalidInputError(f"chosen ({len(chosen)}), best ({len(best)}) and groups ({len(groups)}) must "
                                f"have one entry per evaluated row")
    k = len(model_names)
    if len(chosen) and (min(chosen.min(), best.min()) < 0 or max(chosen.max(), best.max()) >= k):
        raise InvalidInputError(f"model indices must lie in [0, {k}) for models {list(model_names)}")
    rows = []
    for g in np.unique(groups):
        mask = groups == g
        c = np.bincount(chosen[mask], minlength=k) / mask.sum()
        b = np.bincount(best[mask], minlength=k) / mask.sum()
        rows += [{"group": g, "model": m, "chosen": c[j], "best": b[j], "rows": int(mask.sum())}
                 for j, m in enumerate(model_names)]
    return pd.DataFrame(rows, columns=["group", "model", "chosen", "best", "rows"])
