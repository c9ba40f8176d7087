"""The paper's result tables as Markdown files, from the warehouse's evaluation runs (`scout tables`).

Per evaluation run (the latest per dataset and metric): normalized regret ± SE on C₀, C and C ∩ {c_inv = ∞} with
one-sided paired t-test p-values of SCOUT against each router (Tables 1–3), AIQ ± SE per deferral family with
the same tests, and SCOUT's policy by category and elevation beside the truly best model (Fig. 6), as PNG too.
The numbers are the report's (report/regret.py, report/deferral.py, report/policy.py); this writes them as files a
repository can hold and a diff can show.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from report.charts import write_policy_figure
from report.deferral import aiq_table
from report.experiments import slug
from report.markdown import markdown_table
from report.policy import run_policy, which_model_when
from report.regret import SE_CONVENTION, regret_table
from report.runs import BASELINE_ROUTER, ORACLE_ROUTER, SUBSPACES, EvaluationRun, evaluation_runs
from scout.routing.evaluation.stats import MeanSE, paired_one_sided
from warehouse import Warehouse
from warehouse.report_queries import ReportQueries, report_queries

PRIMARY = "scout"  # the router every other is tested against


def _cell(value: object) -> str:
    if value is None:
        return "–"
    if isinstance(value, MeanSE):
        return f"{value.mean:.3f} ± {value.se:.3f}"
    return f"{float(value):.3f}"


def _p(value: float | None) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    return f"{value:.2g}" if value >= 1e-4 else "<1e-4"


def paired_p(per_seed: dict[str, dict[int, float]], other: str, lower_is_better: bool) -> float | None:
    """One-sided paired t-test over the seeds both have: p that PRIMARY is better than ``other``."""
    mine, theirs = per_seed.get(PRIMARY, {}), per_seed.get(other, {})
    seeds = sorted(s for s in set(mine) & set(theirs) if np.isfinite(mine[s]) and np.isfinite(theirs[s]))
    if len(seeds) < 2:
        return None
    a, b = [mine[s] for s in seeds], [theirs[s] for s in seeds]
    if np.allclose(a, b):
        return 1.0  # identical samples: no evidence either way (scipy returns NaN)
    test = paired_one_sided(a, b)
    return test.improve if lower_is_better else test.deteriorate


def _per_seed(rows: Sequence[tuple], value_at: int) -> dict[str, dict[str, dict[int, float]]]:
    """{subspace or family: {router: {seed: value}}} from (router, seed, subspace, ..., value at ``value_at``)."""
    out: dict[str, dict[str, dict[int, float]]] = {}
    for row in rows:
        if row[value_at] is not None:
            out.setdefault(row[2], {}).setdefault(row[0], {})[int(row[1])] = float(row[value_at])
    return out


def regret_markdown(db: ReportQueries, run: EvaluationRun) -> str | None:
    """Normalized regret ± SE per subspace, and p(SCOUT < router) per subspace, one row per router and MP-model."""
    result = regret_table(db, run)
    if result is None:
        return None
    labels, cells = result
    per_seed = _per_seed(db.regret_rows(run.run_id), 3)
    subs = [sub for sub, _ in SUBSPACES]
    headers = ["router", *[name for _, name in SUBSPACES], *[f"p ({PRIMARY} <) {name}" for _, name in SUBSPACES]]
    rows = []
    for label, row in zip(labels, cells):
        pvals = ["–"] * len(subs) if label.startswith("MP-") or label in (PRIMARY, ORACLE_ROUTER) else \
            [_p(paired_p(per_seed.get(sub, {}), label, lower_is_better=True)) for sub in subs]
        rows.append([label, *[_cell(c) for c in row], *pvals])
    seeds = db.seed_count(run.run_id)
    return (markdown_table(headers, rows) + f"\n\nMean regret over {seeds} seeds divided by the input-agnostic "
            f"router's ({BASELINE_ROUTER}) mean regret, ± standard error ({SE_CONVENTION} convention: std ddof 0 / √n) over the "
            f"same mean; lower is better. p: one-sided paired t-test over seeds that {PRIMARY}'s regret is lower "
            "(scipy ttest_rel). MP-<model>: always choose that model.")


def aiq_markdown(db: ReportQueries, run: EvaluationRun) -> str | None:
    """AIQ ± SE per deferral family, and p(SCOUT > router) per family."""
    result = aiq_table(db, run)
    if result is None:
        return None
    families, labels, cells = result
    per_seed = _per_seed(db.aiq_rows(run.run_id), 3)
    headers = ["router", *families, *[f"p ({PRIMARY} >) {f}" for f in families]]
    rows = []
    for label, row in zip(labels, cells):
        pvals = ["–"] * len(families) if label in (PRIMARY, ORACLE_ROUTER, "Zero router") else \
            [_p(paired_p(per_seed.get(f, {}), label, lower_is_better=False)) for f in families]
        rows.append([label, *[_cell(c) for c in row], *pvals])
    return (markdown_table(headers, rows) + "\n\nArea under the deferral curve (AIQ) per cost family, mean ± "
            f"std/√n over seeds; higher is better. p: one-sided paired t-test that {PRIMARY}'s AIQ is higher. Zero router: the "
            "curve of the model choices that ignore the input.")


def _policy_rows(freq: pd.DataFrame) -> list[list[str]]:
    """Per group: rows, the most chosen model and its share, the most often best model and its share."""
    rows = []
    for group, part in freq.groupby("group", sort=False):
        top_c, top_b = part.loc[part["chosen"].idxmax()], part.loc[part["best"].idxmax()]
        rows.append([str(group), str(int(part["rows"].iloc[0])), f"{top_c['model']} ({top_c['chosen']:.0%})",
                     f"{top_b['model']} ({top_b['best']:.0%})"])
    return rows


def policy_markdown(db: ReportQueries, run: EvaluationRun, figures: Path, prefix: str) -> str | None:
    """The primary router's choices by category and by elevation beside the truly best model, with two PNGs."""
    policy = run_policy(db, run)
    if policy is None:
        return None
    parts = []
    for freq, grouping in ((policy.by_category, "category"), (policy.by_elevation, "elevation")):
        name = f"{prefix}_policy_{grouping}.png"
        write_policy_figure(freq, policy.router, f"by {grouping}", figures / name)
        parts.append(markdown_table([grouping, "test views × seeds", f"{policy.router} chooses most",
                                     "truly best most often"], _policy_rows(freq))
                     + f"\n\n![{policy.router} policy by {grouping}]({figures.name}/{name})")
    parts.append(markdown_table(["router", "test views × seeds", "chose the truly best model", "most chosen"],
                                [[r, str(n), f"{share:.1%}", top] for r, n, share, top in policy.agreement()]))
    parts.append(which_model_when(policy.router, policy.by_category, policy.by_elevation))
    return "\n\n".join(parts)


def write_paper_tables(data_dir: Path, out_dir: Path, run_id: str | None = None) -> list[Path]:
    """One Markdown file per evaluation run (the latest per dataset and metric, or ``run_id``) and index.md."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = out_dir / "figures"
    figures.mkdir(exist_ok=True)
    written = []
    with report_queries(Warehouse(data_dir)) as db:
        runs = evaluation_runs(db, run_id)
        index = ["# Benchmark results", "", "Written by `scout tables` from the warehouse below: one file per dataset "
                 "and metric.", "",
                 markdown_table(["dataset", "source", "objects", "invalid", "views", "reconstructions", "failed",
                                 "scores", "features"], [[str(v) for v in row] for row in db.stage_rows()]), ""]
        for run in runs:
            prefix = slug(f"{run.dataset}-{run.metric}")
            seeds = db.seed_count(run.run_id)
            sections = [f"# {run.metric} on {run.dataset}",
                        f"Evaluation run `{run.run_id}`, {seeds} seeds, split {run.params.get('split', 'random')}, "
                        f"models {', '.join(run.params.get('models') or [])}."]
            for title, body in (("Normalized regret (Tables 1–3)", regret_markdown(db, run)),
                                ("AIQ per deferral family", aiq_markdown(db, run)),
                                ("Policy (C₀)", policy_markdown(db, run, figures, prefix))):
                sections += [f"## {title}", body or "(no rows in this run)"]
            path = out_dir / f"{prefix}.md"
            path.write_text("\n\n".join(sections) + "\n")
            written.append(path)
            index.append(f"- [{run.metric} on {run.dataset}]({path.name}): {seeds} seeds")
        if not runs:
            index.append("(no evaluation run in this warehouse yet: run `scout evaluate` or `scout pipeline`)")
        (out_dir / "index.md").write_text("\n".join(index) + "\n")
    return [*written, out_dir / "index.md"]
