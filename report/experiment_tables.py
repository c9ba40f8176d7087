"""The appendix analyses' tables and figures from their stored rows: the summaries of
scout/routing/evaluation/experiments/ as (title, headers, rows) tables, and the figures to draw for each."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from report.experiment_charts import write_scalability_figure, write_sweep_figure
from report.charts import write_policy_figure
from report.runs import SUBSPACES
from scout.routing.evaluation.experiments.policy import policy_summary
from scout.routing.evaluation.experiments.proxy_ablation import proxy_ablation_counts, proxy_ablation_tests
from scout.routing.evaluation.experiments.scalability import scalability_summary
from scout.routing.evaluation.experiments.sweeps import sweep_summary
from scout.routing.evaluation.stats import MeanSE

SUBSPACE_NAMES = dict(SUBSPACES)
PAPER = {"proxy_ablation": 'Table "one-sided t-test p-values" (weighted proxy against its alternatives)',
         "scalability": 'Fig. "number of view-invariant methods"',
         "sweep": 'Figs. "sensitivity of hyperparameters" / "of alpha", kNN k, LR alpha',
         "policy": 'Figs. "oracle and learned policies" (categories, viewpoints)'}
POLICY_GROUPINGS = ("category", "elevation_band")


@dataclass(frozen=True)
class ResultTable:
    title: str
    headers: tuple[str, ...]
    rows: list[list[Any]]


@dataclass(frozen=True)
class ResultFigure:
    """``draw(*args, path)`` writes the PNG ``name`` (inside the results or report figures folder)."""

    name: str
    alt: str
    draw: Any
    args: tuple


def mean_se(mean: float | None, se: float | None) -> MeanSE | float | None:
    """A table cell: mean ± SE, or the mean alone when the SE is undefined (one seed)."""
    return mean if se is None or mean is None else MeanSE(mean, se)


def _subspace(name: str) -> str:
    return SUBSPACE_NAMES.get(name, name)


def proxy_tables(rows: Sequence[Mapping[str, Any]]) -> list[ResultTable]:
    """Per metric the one-sided paired t-tests of the weighted proxy against each alternative, and the counts row."""
    tests = proxy_ablation_tests(rows)
    counts = proxy_ablation_counts(tests)
    return [ResultTable("paired one-sided t-tests over seeds (α = 0.05)",
                        ("metric", "subspace", "alternative", "seeds", "regret weighted", "regret alternative",
                         "p improvement", "p deterioration", "improved", "deteriorated"),
                        [[t["metric"], _subspace(t["subspace"]), t["alternative"], t["n_seeds"], t["regret_weighted"],
                          t["regret_alternative"], t["p_improvement"], t["p_deterioration"], t["improved"],
                          t["deteriorated"]] for t in tests]),
            ResultTable("improvements and deteriorations over the metrics tested",
                        ("subspace", "alternative", "metrics", "improvements", "deteriorations"),
                        [[_subspace(c["subspace"]), c["alternative"], c["metrics"], c["improvements"],
                          c["deteriorations"]] for c in counts])]


def scalability_tables(rows: Sequence[Mapping[str, Any]], convention: str) -> list[ResultTable]:
    order = [name for name, _ in SUBSPACES]
    summary = sorted(scalability_summary(rows, convention),
                     key=lambda s: (order.index(s["subspace"]) if s["subspace"] in order else len(order), s["router"],
                                    s["n_invariant"]))
    return [ResultTable("regret as K view-invariant configurations are added",
                        ("subspace", "router", "K", "retrained per K", "seeds", "regret", "regret / input-agnostic"),
                        [[_subspace(s["subspace"]), s["router"], s["n_invariant"], s["retrained"], s["n_seeds"],
                          mean_se(s["regret_mean"], s["regret_se"]), mean_se(s["normalized_mean"], s["normalized_se"])]
                         for s in summary])]


def sweep_tables(rows: Sequence[Mapping[str, Any]], convention: str) -> list[ResultTable]:
    summary = sweep_summary(rows, convention)
    key = f"{summary[0]['router']}.{summary[0]['param']}" if summary else "sweep"
    return [ResultTable(f"{key} on {_subspace(summary[0]['subspace']) if summary else '-'}",
                        ("value", "seeds", "regret", "regret / input-agnostic"),
                        [[s["value"] if not isinstance(s["value"], bool) else str(s["value"]), s["n_seeds"],
                          mean_se(s["regret_mean"], s["regret_se"]), mean_se(s["normalized_mean"], s["normalized_se"])]
                         for s in summary])]


def policy_tables(rows: Sequence[Mapping[str, Any]]) -> list[ResultTable]:
    """One table per (router, subspace): per grouping, group and model the share chosen and the share truly best."""
    summary = policy_summary(rows)
    tables: dict[tuple[str, str], list[list[Any]]] = {}
    for s in summary:
        tables.setdefault((s["router"], s["subspace"]), []).append(
            [s["grouping"], s["group"], s["model"], s["n_seeds"], s["chosen_share"], s["best_share"]])
    return [ResultTable(f"{router} on {_subspace(subspace)}: chosen vs truly best",
                        ("grouping", "group", "model", "seeds", "share chosen", "share truly best"), body)
            for (router, subspace), body in tables.items()]


def analysis_tables(analysis: str, rows: Sequence[Mapping[str, Any]], convention: str = "ycb") -> list[ResultTable]:
    """The tables of one analysis's rows (proxy ablation: the rows of all its metrics together)."""
    if not rows:
        return []
    if analysis == "proxy_ablation":
        return proxy_tables(rows)
    if analysis == "scalability":
        return scalability_tables(rows, convention)
    if analysis == "sweep":
        return sweep_tables(rows, convention)
    return policy_tables(rows)


def _policy_frequencies(summary: list[dict], router: str, subspace: str, grouping: str) -> pd.DataFrame:
    mine = [s for s in summary if (s["router"], s["subspace"], s["grouping"]) == (router, subspace, grouping)]
    return pd.DataFrame([{"group": s["group"], "model": s["model"], "chosen": s["chosen_share"] or 0.0,
                          "best": s["best_share"] or 0.0} for s in mine], columns=["group", "model", "chosen", "best"])


def analysis_figures(analysis: str, rows: Sequence[Mapping[str, Any]], prefix: str, convention: str = "ycb",
                     routers: Sequence[str] | None = None) -> list[ResultFigure]:
    """The figures of one run's rows, named ``<prefix>_<what>.png``; policy figures for ``routers`` (default all)."""
    if not rows:
        return []
    if analysis == "scalability":
        return [ResultFigure(f"{prefix}_regret.png", "regret against the number of view-invariant options",
                             write_scalability_figure, (scalability_summary(rows, convention),))]
    if analysis == "sweep":
        summary = sweep_summary(rows, convention)
        return [ResultFigure(f"{prefix}_curve.png", f"{summary[0]['router']}.{summary[0]['param']} sweep",
                             write_sweep_figure, (summary,))]
    if analysis == "policy":
        summary = policy_summary(rows)
        out = []
        for router in dict.fromkeys(s["router"] for s in summary):
            if routers is not None and router not in routers:
                continue
            for subspace in dict.fromkeys(s["subspace"] for s in summary if s["router"] == router):
                for grouping in POLICY_GROUPINGS:
                    freq = _policy_frequencies(summary, router, subspace, grouping)
                    name = f"{prefix}_{router}_{subspace}_{grouping}.png"
                    out.append(ResultFigure(name, f"{router} policy on {subspace} by {grouping}", write_policy_figure,
                                            (freq, router, f"by {grouping.replace('_', ' ')} on {_subspace(subspace)}")))
        return out
    return []  # the proxy ablation is a table in the paper
