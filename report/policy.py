"""The report's Policy section: which model each router chooses by category and by elevation, beside the truly
best one, and a few sentences reading scout's policy."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from report.charts import write_policy_figure
from report.html import Section, esc, figure, join_words, note, table
from report.jobs import FigureJob
from report.runs import BASELINE_ROUTER, ORACLE_ROUTER, EvaluationRun, in_order, run_heading
from scout.routing.evaluation.stats import elevation_band, policy_frequencies
from warehouse.report_queries import ReportQueries

MAX_ELEVATION_GROUPS = 8  # more distinct elevations than this are grouped into low/high bands


def _primary_router(routers: Sequence[str]) -> str:
    """The router whose policy is drawn: scout if evaluated, else the first that is neither baseline nor oracle."""
    if "scout" in routers:
        return "scout"
    others = [r for r in routers if r not in (BASELINE_ROUTER, ORACLE_ROUTER)]
    return (others or list(routers))[0]


def _elevation_groups(elevations: np.ndarray) -> np.ndarray:
    """'35°'-style labels, or low/high bands when there are too many distinct elevations to show."""
    known = ~pd.isna(elevations)
    values = np.where(known, elevations, 0.0).astype(float)
    if len(np.unique(values[known])) > MAX_ELEVATION_GROUPS:
        labels = np.char.add(elevation_band(values).astype(str), " elevations")
    else:
        labels = np.array([f"{v:g}°" for v in values])
    return np.where(known, labels, "unknown")


def _by_elevation_order(freq: pd.DataFrame, groups: np.ndarray, elevations: np.ndarray) -> pd.DataFrame:
    """The frequency rows with their groups sorted by elevation (not as strings: 5° before 22.5°)."""
    order = pd.Series(np.where(pd.isna(elevations), np.inf, elevations).astype(float)).groupby(groups).min()
    return freq.set_index("group").loc[list(order.sort_values().index)].reset_index()


def _top(freq: pd.DataFrame, column: str) -> dict[str, str]:
    """Per group, the model with the largest share in ``column`` (first in model order on ties)."""
    return {g: rows.loc[rows[column].idxmax(), "model"] for g, rows in freq.groupby("group", sort=False)}


def _most_chosen_clauses(freq: pd.DataFrame, prep: str) -> list[str]:
    """'lathe most on Bottle and Can' per model that is the router's most frequent choice somewhere."""
    by_model: dict[str, list[str]] = {}
    for group, model in _top(freq, "chosen").items():
        by_model.setdefault(model, []).append(group)
    return [f"{model} most {prep} {join_words(groups)}" for model, groups in by_model.items()]


def which_model_when(router: str, by_category: pd.DataFrame, by_elevation: pd.DataFrame) -> str:
    """A few sentences reading the policy: which model the router picks most where, and where the oracle disagrees."""
    sentences = [f"Under C₀, {router} chooses " + "; ".join(_most_chosen_clauses(by_category, "on")) + ".",
                 "By elevation it chooses " + "; ".join(_most_chosen_clauses(by_elevation, "from")) + "."]
    best, chosen = _top(by_category, "best"), _top(by_category, "chosen")
    differ = [f"on {g} the truly best model is most often {best[g]} ({router} picks {chosen[g]} most)"
              for g in best if best[g] != chosen[g]]
    sentences.append("Where it departs from the oracle: " + "; ".join(differ) + "." if differ else
                     "In every category its most frequent choice is also the most frequent truly best model.")
    return " ".join(sentences)


@dataclass(frozen=True)
class Policy:
    """One run's choices: every router's, and the primary router's by category and by elevation."""

    choices: pd.DataFrame
    routers: list[str]
    router: str
    by_category: pd.DataFrame
    by_elevation: pd.DataFrame

    def agreement(self) -> list[list[object]]:
        """[router, test views × seeds, share that chose the truly best, most chosen model] per router."""
        return [[r, int((self.choices["router"] == r).sum()), float((g["chosen"] == g["best"]).mean()),
                 g["chosen"].value_counts().idxmax()]
                for r in self.routers for g in [self.choices[self.choices["router"] == r]]]


def run_policy(db: ReportQueries, run: EvaluationRun) -> Policy | None:
    """The run's policy tables; None when it recorded no choices with known views."""
    choices = db.choices(run.run_id)
    if choices.empty:
        return None
    routers = in_order(set(choices["router"]), run.routers)
    models = in_order(set(choices["chosen"]) | set(choices["best"]), run.params.get("models") or [])
    index = {m: j for j, m in enumerate(models)}
    router = _primary_router(routers)
    mine = choices[choices["router"] == router]
    chosen, best = mine["chosen"].map(index).to_numpy(), mine["best"].map(index).to_numpy()
    elevations = mine["elevation"].to_numpy(dtype=float, na_value=np.nan)
    groups = _elevation_groups(elevations)
    by_cat = policy_frequencies(chosen, best, mine["category"].to_numpy(), models)
    by_elev = _by_elevation_order(policy_frequencies(chosen, best, groups, models), groups, elevations)
    return Policy(choices, routers, router, by_cat, by_elev)


def policy_section(db: ReportQueries, runs: list[EvaluationRun], jobs: list[FigureJob]) -> Section:
    if not runs:
        return Section("policy", "Policy", note("no evaluation yet — run scout evaluate"))
    parts = []
    for run in runs:
        parts.append(run_heading(run, "Policy"))
        policy = run_policy(db, run)
        if policy is None:
            parts.append(note("this run recorded no choices with known views (evaluation_choices)"))
            continue
        parts.append(table(f"table-agreement-{run.index}", ["router", "test views × seeds", "chose the best",
                                                            "most chosen"], policy.agreement()))
        imgs = []
        for freq, grouping, name in ((policy.by_category, "category", f"policy_{run.index}_category.png"),
                                     (policy.by_elevation, "elevation", f"policy_{run.index}_elevation.png")):
            jobs.append(FigureJob(write_policy_figure, (freq, policy.router, f"by {grouping}"), (name,)))
            imgs.append(figure(f"figures/{name}", f"policy by {grouping}"))
        parts.append(f'<div class="figs">{"".join(imgs)}</div>')
        parts.append(f'<p class="policy">{esc(which_model_when(policy.router, policy.by_category, policy.by_elevation))}</p>')
    return Section("policy", "Policy", "".join(parts))
