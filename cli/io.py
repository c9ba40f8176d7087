"""`scout import npz` and `scout export npz`: score data in the released SCOUT .npz format."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.context import console, warehouse

app = typer.Typer()
import_app = typer.Typer(help="Import score data (the released SCOUT .npz format).", no_args_is_help=True)
export_app = typer.Typer(help="Export score data.", no_args_is_help=True)
app.add_typer(import_app, name="import")
app.add_typer(export_app, name="export")


@import_app.command("npz")
def import_npz_cmd(file: Path = typer.Argument(..., help="A released SCOUT .npz (y_all, all_embeddings, all_metadata)."),
                   name: str = typer.Option(..., help="Dataset name."),
                   metric: str = typer.Option(..., help="Which metric y_all holds (dcd, cd_l1, iou, ...)."),
                   categories: Optional[Path] = typer.Option(None, help="CSV with Model Name,Category.")) -> None:
    """Import released SCOUT data as a dataset with scores and features (nothing is written on bad input)."""
    from warehouse.npz.io import import_npz

    console.print(f"imported {file}: {import_npz(warehouse(), file, name, metric, categories)}")


@export_app.command("npz")
def export_npz_cmd(file: Path = typer.Argument(..., help="The .npz to write."),
                   dataset: str = typer.Option(..., help="Dataset."), metric: str = typer.Option("dcd", help="Metric."),
                   extractor: Optional[str] = typer.Option(None, help="Feature extractor (default: the dataset's)."),
                   categories: Optional[Path] = typer.Option(None, help="Also write the objects' categories here "
                                                             "(the CSV `scout import npz --categories` reads).")
                   ) -> None:
    """Write a dataset's scores and features in the released SCOUT .npz format."""
    from warehouse.npz.io import export_categories, export_npz

    wh = warehouse(read_only=True)
    console.print(f"wrote {export_npz(wh, file, dataset, metric, extractor)}")
    if categories is not None:
        console.print(f"wrote {export_categories(wh, categories, dataset)}")
