"""`scout report` and `scout tables`: the HTML report and the paper's Markdown tables of the warehouse, built in this
process (no Prefect start-up)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.context import State, console

app = typer.Typer()


@app.command()
def report(out: Optional[Path] = typer.Option(None, help="Output folder (default: <data-dir>/report)."),
           run_id: Optional[str] = typer.Option(None, help="Evaluation run (default: the latest).")) -> None:
    """Write the HTML report (dataset, models, regret tables, deferral curves, policy) and print its path."""
    from report import build_report

    console.print(str(build_report(State.data_dir, out, run_id)))


@app.command()
def tables(out: Path = typer.Option(..., help="Folder for one Markdown file per dataset and metric (+ figures/)."),
           run_id: Optional[str] = typer.Option(None, help="Evaluation run (default: the latest per dataset and metric).")
           ) -> None:
    """Write the paper's result tables as Markdown: normalized regret ± SE with paired t-tests of SCOUT against each
    router (Tables 1-3), AIQ per deferral family, and SCOUT's policy by category and elevation."""
    from report.paper_tables import write_paper_tables

    for path in write_paper_tables(State.data_dir, out, run_id):
        console.print(str(path))
