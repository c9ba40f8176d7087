"""`scout init` and `scout datasets add|list`: the warehouse and its ground-truth datasets."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.context import console, warehouse
from cli.options import Format, OutputFormat, Units
from cli.output import print_listing

app = typer.Typer()
datasets_app = typer.Typer(help="Add and list ground-truth datasets.", no_args_is_help=True)
app.add_typer(datasets_app, name="datasets")


@app.command()
def init() -> None:
    """Create the data directory and an up-to-date warehouse."""
    wh = warehouse()
    console.print(f"warehouse {wh.path} at schema version {wh.schema_version()}")


@datasets_app.command("add")
def datasets_add(
    source: str = typer.Argument(..., help="builtin | ycb-pip | gso | ycb | bigbird | folder"),
    path: Optional[Path] = typer.Argument(None, help="Root folder of the dataset (not for builtin, ycb-pip)."),
    name: Optional[str] = typer.Option(None, help="Dataset name (default: the source name)."),
    objects: Optional[int] = typer.Option(None, "--objects", min=1, help="builtin: how many objects (default 24)."),
    seed: int = typer.Option(0, min=0, help="builtin: generator seed."),
    limit: Optional[int] = typer.Option(None, min=1, help="Read at most this many objects."),
    units: Optional[Units] = typer.Option(None, help="folder: the unit of the files' coordinates (default m)."),
) -> None:
    """Read a dataset source into the warehouse (invalid objects are recorded with the reason; an object whose file
    changed since it was added replaces its row, and what was derived from the old file is recomputed)."""
    from flows.catalog import add_dataset
    from flows.checks import check_catalog_options

    check_catalog_options(source, objects, limit, units.value if units else None)  # before the warehouse opens
    summary = add_dataset(warehouse(), source, path, name, objects, seed, limit, units.value if units else None)
    console.print(f"dataset {summary['dataset']}: {summary['objects']} objects read, {summary['added']} new,"
                  f" {len(summary['replaced'])} replaced, {len(summary['invalid'])} invalid")
    for line in summary["replaced"]:
        console.print(f"  [cyan]replaced[/cyan] {line}")
    for line in summary["invalid"]:
        console.print(f"  [yellow]invalid[/yellow] {line}")


@datasets_app.command("list")
def datasets_list(format: Format = OutputFormat.table) -> None:
    """List datasets with their object counts."""
    from warehouse.lookups import dataset_listing

    print_listing(dataset_listing(warehouse(read_only=True)), format)
