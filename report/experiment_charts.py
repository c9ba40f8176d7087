"""Figures of the appendix analyses: regret against the number of view-invariant options, and one-at-a-time sweep
curves, each with ± standard error bars and a marker on every point (a one-point curve stays visible; one that
coincides with another is drawn smaller and hollow, and says so in the legend). matplotlib's Agg canvas through ``Figure``, no pyplot state."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from report.runs import SUBSPACES

_NAMES = dict(SUBSPACES)
_MARKERS = "osD^v<>pX*"
_STYLES = ("-", "--", "-.", ":")


def _se(values: Sequence[float | None]) -> np.ndarray:
    return np.array([0.0 if v is None else v for v in values], dtype=float)


def write_scalability_figure(summary: list[dict], path: Path) -> None:
    """One panel per subspace: regret / input-agnostic against K (symlog: K = 0 is on the axis), one curve per
    router, labelled with whether it was retrained per K (coupled) or trained once (decoupled)."""
    subspaces = [s for s, _ in SUBSPACES if any(r["subspace"] == s for r in summary)]
    fig = Figure(figsize=(4.2 * max(len(subspaces), 1), 3.6), dpi=100)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.15, top=0.86, wspace=0.28)
    routers = list(dict.fromkeys(r["router"] for r in summary))
    for p, sub in enumerate(subspaces):
        ax = fig.add_subplot(1, len(subspaces), p + 1)
        drawn: dict[tuple, str] = {}
        for i, router in enumerate(routers):
            points = sorted((r for r in summary if r["router"] == router and r["subspace"] == sub),
                            key=lambda r: r["n_invariant"])
            if not points:
                continue
            k = np.array([r["n_invariant"] for r in points], dtype=float)
            mean = np.array([np.nan if r["normalized_mean"] is None else r["normalized_mean"] for r in points])
            how = "retrained per K" if points[0]["retrained"] else "trained once"
            same = drawn.setdefault((tuple(k), tuple(np.round(mean, 12))), router)
            label = f"{router} ({how})" + (f" = {same}" if same != router else "")
            ax.errorbar(k, mean, yerr=_se([r["normalized_se"] for r in points]), marker=_MARKERS[i % len(_MARKERS)],
                        linestyle=_STYLES[i % len(_STYLES)], ms=9 - 2 * min(i, 3), mfc="none" if i else None,
                        capsize=2, lw=1.4, label=label)
        ax.set_xscale("symlog", linthresh=1)
        ax.set_xlabel("view-invariant options K")
        ax.set_ylabel("regret / input-agnostic")
        ax.set_title(_NAMES.get(sub, sub))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("Regret over the viewpoint-dependent models as scanners are added (mean ± SE over seeds)",
                 fontsize=10)
    fig.savefig(path)


def _numeric(values: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def write_sweep_figure(summary: list[dict], path: Path) -> None:
    """Regret / input-agnostic (mean ± SE over seeds) against the swept setting's value; a log axis when the
    values are positive and span two decades or more, categories when they are not numbers."""
    values = [s["value"] for s in summary]
    fig = Figure(figsize=(5.0, 3.5), dpi=100)
    fig.subplots_adjust(left=0.15, right=0.97, bottom=0.15, top=0.88)
    ax = fig.add_subplot()
    x = np.array(values, dtype=float) if _numeric(values) else np.arange(len(values), dtype=float)
    mean = np.array([np.nan if s["normalized_mean"] is None else s["normalized_mean"] for s in summary])
    ax.errorbar(x, mean, yerr=_se([s["normalized_se"] for s in summary]), marker="o", ms=5, capsize=3, lw=1.5)
    if _numeric(values) and min(values) > 0 and max(values) / min(values) >= 100:
        ax.set_xscale("log")
    if not _numeric(values):
        ax.set_xticks(x, [str(v) for v in values])
    first = summary[0] if summary else {"router": "?", "param": "?", "subspace": "?"}
    ax.set_xlabel(f"{first['router']}.{first['param']}")
    ax.set_ylabel("regret / input-agnostic")
    ax.set_title(f"Sweep of {first['router']}.{first['param']} on {_NAMES.get(first['subspace'], first['subspace'])}"
                 f" ({summary[0]['n_seeds'] if summary else 0} seeds)", fontsize=10)
    ax.grid(alpha=0.3)
    fig.savefig(path)
