"""Build the static HTML report: dataset, models, regret tables, deferral curves and AIQ, policy by category and
elevation, the appendix analyses (scout experiment), read from the warehouse into ``index.html`` plus PNGs
(offline: no external assets).

A section whose data is not in the warehouse yet says which command produces it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from report.dataset import dataset_section
from report.deferral import deferral_section
from report.experiments import experiments_section
from report.grasp import grasp_section
from report.html import render_page
from report.jobs import FigureJob, draw_in_process
from report.models import models_section
from report.policy import policy_section
from report.regret import regret_section
from report.runs import evaluation_runs
from scout.atomic import write_bytes_atomic
from scout.ids import file_sha256, stable_hash
from warehouse import Warehouse
from warehouse.report_queries import ReportQueries, report_queries

PACKAGE = Path(__file__).parent
DrawFigures = Callable[[list[FigureJob], Path], None]


def code_digest() -> list[str]:
    """sha256 of every file of the report's code and templates: a changed report is a new page."""
    return [file_sha256(str(p)) for p in sorted(PACKAGE.rglob("*")) if p.suffix in (".py", ".html", ".css")]


def warehouse_state(db: ReportQueries, run_id: str | None) -> str:
    """A digest of everything the page depends on: every table's row count and order-free row hash, the
    requested run, and the report code itself. Equal digests mean an identical page (exact shortcut)."""
    return stable_hash(db.table_digests(), run_id, code_digest())


def build_report(data_dir: Path, out_dir: Path | None = None, run_id: str | None = None,
                 draw: DrawFigures = draw_in_process) -> Path:
    """Write ``index.html`` and its figures (default ``<data_dir>/report/``) and return the page's path.

    A page already built from the same warehouse state (``.state`` beside it) is kept as it is: rendering
    the contact sheets is most of a report's time and the result would be the same. ``draw`` renders the
    figure jobs (in this process by default; report.tasks draws them as Prefect tasks).
    """
    wh = Warehouse(data_dir, read_only=True)
    out = Path(out_dir) if out_dir is not None else wh.data_dir / "report"
    page, stamp = out / "index.html", out / ".state"
    figures = out / "figures"
    jobs: list[FigureJob] = []
    with report_queries(wh) as db:
        state = warehouse_state(db, run_id)
        if page.is_file() and stamp.is_file() and stamp.read_text() == state:
            return page
        runs = evaluation_runs(db, run_id)
        sections = [dataset_section(db, jobs), models_section(db, jobs), regret_section(db, runs),
                    deferral_section(db, runs, jobs), policy_section(db, runs, jobs), experiments_section(db, jobs),
                    grasp_section(db, jobs)]
        version = db.schema_version()
    figures.mkdir(parents=True, exist_ok=True)
    draw(jobs, figures)
    stamp.unlink(missing_ok=True)  # a crash while writing must not leave an old stamp beside a new page
    write_bytes_atomic(page, render_page(sections, f"warehouse {wh.path} · schema version {version}").encode())
    write_bytes_atomic(stamp, state.encode())
    return page
