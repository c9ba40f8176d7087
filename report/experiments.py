"""The appendix analyses as results: Markdown tables and PNG figures under a results folder (`scout experiment`
writes them, default ``<data-dir>/results/experiments/<analysis>/``), and the report's Experiments section."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from report.experiment_tables import PAPER, ResultFigure, ResultTable, analysis_figures, analysis_tables
from report.html import Section, caption, esc, figure, fmt, note, table
from report.jobs import FigureJob, as_dict
from report.markdown import markdown_table
from scout.atomic import write_bytes_atomic
from warehouse import Warehouse
from warehouse.experiments import experiment_rows, experiment_run_rows
from warehouse.report_queries import ReportQueries

FOLDERS = {"proxy_ablation": "proxy-ablation", "scalability": "scalability", "sweep": "sweep", "policy": "policy"}
ORDER = tuple(FOLDERS)
REPORT_POLICY_ROUTERS = ("scout",)  # the report draws scout's policy; the results folder every router's


@dataclass(frozen=True)
class ExperimentRun:
    run_id: str
    analysis: str
    dataset: str
    metric: str
    params: dict
    created_at: str

    @property
    def variant(self) -> dict:
        return self.params.get("variant") or {}

    @property
    def convention(self) -> str:
        """The SE convention of the paper's notebooks: GSO's (ddof 1) under a GSO profile, else YCB's (ddof 0)."""
        return "gso" if str(self.params.get("profile") or "").endswith("gso") else "ycb"


def slug(text: str) -> str:
    """A file-name part: letters, digits, dot, dash and underscore only."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "x"


def describe(runs: Sequence[ExperimentRun], seeds: Sequence[int]) -> list[str]:
    """What a reader needs to trust the numbers: data, split, scanner option, settings, seeds, the paper's item."""
    first = runs[0]
    split = first.params.get("split")
    if isinstance(split, dict):
        where = (f"trained on {', '.join(split['train'])}, measured on every view of {split['test']} (the seeds move "
                 "only the training side's folds)")
    else:
        where = f"dataset {first.dataset}, {split} split (object-disjoint, by seed)"
    overrides = first.params.get("overrides") or {}
    settings = (f"profile {first.params.get('profile') or 'metric defaults'}"
                + (f", overrides {', '.join(f'{k}={v}' for k, v in overrides.items())}" if overrides else ""))
    scanner = first.params.get("scanner")
    lines = [f"Reproduces: {PAPER[first.analysis]}.", f"Data: {where}; metrics {', '.join(r.metric for r in runs)}; "
             f"{first.params.get('n_objects')} objects, {first.params.get('n_rows')} views; models "
             f"{', '.join(first.params.get('models') or [])}.", f"Router settings: {settings}."]
    if scanner is not None:
        lines.append(f"View-invariant option (--scanner): {scanner}.")
    if seeds:
        lines.append(f"Seeds: {len(seeds)} ({min(seeds)}–{max(seeds)}); mean ± SE over seeds "
                     f"({first.convention.upper()} convention).")
    lines.append(f"Runs: {', '.join(r.run_id for r in runs)}.")
    return lines


def result_markdown(result: ResultTable) -> str:
    rows = [[fmt(v) for v in row] for row in result.rows]
    return f"**{result.title}**\n\n" + markdown_table(result.headers, rows) + "\n"


def _runs(rows: list[dict]) -> list[ExperimentRun]:
    return [ExperimentRun(r["run_id"], r["analysis"], r["dataset"], r["metric"], as_dict(r["params"]),
                          r["created_at"]) for r in rows]


def unit_name(run: ExperimentRun) -> str:
    """``<analysis>/<file name>`` of a run's result: per dataset and metric (and sweep), the proxy ablation's metrics
    together."""
    name = slug(run.dataset)
    if run.analysis != "proxy_ablation":
        name += f"_{slug(run.metric)}"
    if run.analysis == "sweep":
        name += f"_{slug(run.variant['router'])}.{slug(run.variant['param'])}"
    return f"{run.analysis}/{name}"


def _units(runs: Sequence[ExperimentRun]) -> list[tuple[str, list[ExperimentRun]]]:
    """(unit name, runs) of each result, in the runs' order."""
    out: dict[str, list[ExperimentRun]] = {}
    for run in runs:
        out.setdefault(unit_name(run), []).append(run)
    return list(out.items())


def _draw(fig: ResultFigure, directory: Path) -> Path:
    path = directory / fig.name
    fig.draw(*fig.args, path)
    return path


def write_results(wh: Warehouse, run_ids: Sequence[str], root: Path, seeds: Sequence[int] | None = None) -> list[Path]:
    """Write each run's Markdown (tables, what they reproduce, how they were made) and PNGs under
    ``root/<analysis>/``, summarising ``seeds`` (default: every stored seed); returns the Markdown files."""
    written = []
    for unit, runs in _units(_runs(experiment_run_rows(wh, run_ids))):
        analysis, name = unit.split("/")
        folder = Path(root) / FOLDERS[analysis]
        folder.mkdir(parents=True, exist_ok=True)
        rows = [r for run in runs for r in experiment_rows(wh, run.run_id, analysis, run.metric, seeds)]
        used = sorted({r["seed"] for r in rows})
        text = f"# {analysis.replace('_', ' ')}: {name}\n\n" + "".join(f"{line}\n\n" for line in describe(runs, used))
        text += "\n".join(result_markdown(t) for t in analysis_tables(analysis, rows, runs[0].convention))
        if not rows:
            text += "No rows for these seeds yet.\n"
        for fig in analysis_figures(analysis, rows, name, runs[0].convention):
            text += f"\n![{fig.alt}]({_draw(fig, folder).name})\n"
        path = folder / f"{name}.md"
        write_bytes_atomic(path, text.encode())
        written.append(path)
    return written


def _latest(runs: list[ExperimentRun]) -> list[ExperimentRun]:
    """The latest run per result and metric (a sweep: per setting swept): the configuration asked for last."""
    seen: dict[tuple, ExperimentRun] = {}
    for run in sorted(runs, key=lambda r: r.created_at):
        seen[(unit_name(run), run.metric)] = run
    return sorted(seen.values(), key=lambda r: (ORDER.index(r.analysis), r.dataset, r.metric, r.created_at))


def experiments_section(db: ReportQueries, jobs: list[FigureJob]) -> Section:
    """Per analysis the latest runs' tables and figures (every stored seed), with what each reproduces."""
    runs = _latest(_runs(db.experiment_runs()))
    if not runs:
        return Section("experiments", "Experiments",
                       note("no appendix analysis yet — run scout experiment all (or proxy-ablation, scalability, "
                            "sweep, policy)"))
    parts = []
    for i, (unit, members) in enumerate(_units(runs)):
        analysis = members[0].analysis
        rows = [r for run in members for r in db.experiment_rows(run.run_id, analysis, run.metric)]
        used = sorted({r["seed"] for r in rows})
        parts.append(f"<h3>{esc(unit.replace('/', ': '))}</h3>" + "".join(caption(line) for line in
                                                                          describe(members, used)))
        for j, result in enumerate(analysis_tables(analysis, rows, members[0].convention)):
            parts.append(f"<h4>{esc(result.title)}</h4>" + table(f"table-experiment-{i}-{j}", result.headers,
                                                                  result.rows))
        imgs = []
        for fig in analysis_figures(analysis, rows, f"experiment_{i}", members[0].convention, REPORT_POLICY_ROUTERS):
            jobs.append(FigureJob(fig.draw, fig.args, (fig.name,)))
            imgs.append(figure(f"figures/{fig.name}", fig.alt))
        if imgs:
            parts.append(f'<div class="figs">{"".join(imgs)}</div>')
    return Section("experiments", "Experiments", "".join(parts))
