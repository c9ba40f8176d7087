"""The grasp experiments' tables (the paper's Table 5 and Table 7 layouts), as Markdown for results/grasp/ and as
the report's Grasping section, both from the same warehouse rows."""

from __future__ import annotations

import shutil
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from report.html import Section, caption, esc, figure, note, table
from report.jobs import FigureJob, as_dict
from report.markdown import markdown_table
from warehouse.grasp_queries import choices, grasp_cells, latest_experiment, pick_cells
from warehouse.report_queries import ReportQueries

SETTING_COLUMNS = (("novel_object", "SCOUT (novel obj.)"), ("novel_view", "SCOUT (novel view)"))
Table = tuple[list[str], list[list[str]]]


def _chosen_label(models: list[str]) -> str:
    """The model chosen on an object's views: one name, or each with its count."""
    counts = {m: models.count(m) for m in dict.fromkeys(models)}
    return next(iter(counts)) if len(counts) == 1 else ", ".join(f"{m} ×{n}" for m, n in counts.items())


def _cell(values: Sequence[float | None]) -> str:
    return " / ".join("—" if v is None or not np.isfinite(v) else f"{v:.4f}" for v in values)


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def table5(cells: list[tuple], picked: list[tuple], models: list[str], metrics: Sequence[str]) -> Table:
    """Object rows (``metrics`` of each model, averaged over the object's experiment views; the model SCOUT chose
    in each setting) and the mean row (over objects; SCOUT's columns: the values of what it chose)."""
    value = {(v, m, k): x for _, v, m, k, x in cells}
    views: dict[str, list[str]] = defaultdict(list)
    for name, v, *_ in cells:
        if v not in views[name]:
            views[name].append(v)
    chosen = {(v, s): m for v, s, m in picked}
    rows, per_object = [], defaultdict(list)  # column -> [per-object metric tuple]
    for name, vs in views.items():
        row = [name]
        for model in models:
            means = [_mean([value[(v, model, k)] for v in vs if (v, model, k) in value]) for k in metrics]
            per_object[model].append(means)
            row.append(_cell(means))
        for setting, _ in SETTING_COLUMNS:
            picks = [(v, chosen[(v, setting)]) for v in vs if (v, setting) in chosen]
            row.append(_chosen_label([m for _, m in picks]) if picks else "—")
            per_object[setting].append([_mean([value[(v, m, k)] for v, m in picks if (v, m, k) in value])
                                        for k in metrics])
        rows.append(row)
    mean = ["mean"] + [_cell([_mean([o[i] for o in per_object[c] if o[i] is not None]) for i in range(len(metrics))])
                       for c in (*models, *(s for s, _ in SETTING_COLUMNS))]
    return ["object", *models, *(label for _, label in SETTING_COLUMNS)], rows + [mean]


def pick_table(picks: list[tuple], picked: list[tuple], models: list[str]) -> Table:
    """Model rows (and SCOUT's choices per setting) by object columns: successes/attempts over the object's views,
    and the mean success rate over objects."""
    result = {(v, m): (s, a) for _, v, m, s, a in picks}
    objects: dict[str, list[str]] = defaultdict(list)
    for name, v, *_ in picks:
        if v not in objects[name]:
            objects[name].append(v)
    chosen = {(v, s): m for v, s, m in picked}
    rows = []
    for label, pick_of in [(m, lambda v, m=m: m) for m in models] + [
            (title, lambda v, s=s: chosen.get((v, s))) for s, title in SETTING_COLUMNS]:
        row, rates = [label], []
        for vs in objects.values():
            got = [result[(v, pick_of(v))] for v in vs if (v, pick_of(v)) in result]
            s, a = sum(g[0] for g in got), sum(g[1] for g in got)
            row.append(f"{s}/{a}" if a else "—")
            if a:
                rates.append(s / a)
        row.append(f"{np.mean(rates):.2f}" if rates else "—")
        rows.append(row)
    return ["model", *objects, "mean rate"], rows


def results_markdown(title: str, main: Table, experiment_id: str, params: dict,
                     extra: Sequence[tuple[str, Table]] = (), figures: dict | None = None) -> str:
    """The results file: the table, its settings, any extra tables and the per-object figures' links."""
    parts = [f"# {title}", "", markdown_table(*main), "",
             f"experiment `{experiment_id}`: router `{params.get('router')}` trained on `{params.get('metric')}` "
             f"({params.get('extractor')} features); SCOUT's columns name the model it chose at zero cost (C0); novel "
             "view = the view's viewpoint held out of training, novel object = the whole object held out."]
    for heading, t in extra:
        parts += ["", f"## {heading}", "", markdown_table(*t)]
    if figures and figures.get("files"):
        parts += ["", "## Figures", ""] + [f"![{name}](figures/{file})" for name, file in figures["files"].items()]
    return "\n".join(parts) + "\n"


def _copy(source: Path, target: Path) -> None:
    shutil.copyfile(source, target)


def grasp_section(db: ReportQueries, jobs: list[FigureJob]) -> Section:
    """Table 5 and Table 7 of the latest `scout experiment grasp` / `pick`, with the per-object figures."""
    body = []
    grasp = latest_experiment(db.con, "grasp")
    if grasp is None:
        body.append(note("No grasp experiment yet: `scout experiment grasp` computes Table 5."))
    else:
        experiment_id, routing_id, params, created = grasp
        params = as_dict(params)
        cells = grasp_cells(db.con, params["view_ids"], params["models"], ["grasp_collision", "iou", "grasp_success"])
        picked = choices(db.con, routing_id, params["view_ids"])
        headers, rows = table5(cells, picked, params["models"], ("grasp_collision", "iou"))
        body += ["<h3>Grasp collision rate ↓ / mesh-IoU ↑ (Table 5)</h3>",
                 caption(f"experiment {experiment_id}, {created}: Robotiq 2F-85, 100 proposals per reconstruction; "
                         f"{params['router']} trained on {params['metric']}"),
                 table("grasp-table5", headers, rows)]
        headers, rows = table5(cells, picked, params["models"], ("grasp_success",))
        body += ["<h4>Grasp success proxy ↑</h4>", table("grasp-success", headers, rows)]
        folder = Path(db.path).parent / "results" / "grasp" / "figures"
        for name in params["objects"]:
            source = folder / f"{name}-{experiment_id[-8:]}.png"
            if source.is_file():
                target = f"grasp-{source.name}"
                jobs.append(FigureJob(_copy, (source,), (target,)))
                body.append(figure(f"figures/{target}", f"grasps on {name}"))
    pick = latest_experiment(db.con, "pick")
    if pick is None:
        body.append(note("No pick experiment yet: `scout experiment pick` computes Table 7 in simulation."))
    else:
        experiment_id, routing_id, params, created = pick
        params = as_dict(params)
        picks = pick_cells(db.con, params["pick_version"], params["view_ids"], params["models"])
        headers, rows = pick_table(picks, choices(db.con, routing_id, params["view_ids"]), params["models"])
        body += ["<h3>Simulated Franka pick success (Table 7)</h3>",
                 caption(f"experiment {experiment_id}, {created}: {params['attempts']} grasps per view planned on the "
                         f"reconstruction, executed on the ground truth in PyBullet"),
                 table("grasp-table7", headers, rows)]
    return Section("grasping", "Grasping", "".join(body) if body else esc(""))
