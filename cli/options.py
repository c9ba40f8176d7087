"""Options several commands share, and the parsing of their comma-separated values."""

from __future__ import annotations

from enum import Enum
from typing import Annotated, Optional

import typer

DaskAddress = Annotated[Optional[str], typer.Option(
    envvar="SCOUT_DASK_ADDRESS", help="tcp://host:port of a Dask scheduler (default: a local cluster).")]
Workers = Annotated[int, typer.Option(min=1, max=256, help="Local Dask worker processes when no --dask-address.")]
Size = Annotated[int, typer.Option(min=16, max=4096, help="Image width and height in pixels.")]
Dataset = Annotated[Optional[str], typer.Option(help="Only this dataset.")]
Extractor = Annotated[str, typer.Option(help="Feature extractor (handcrafted, backbone:<name>).")]
DatasetExtractor = Annotated[Optional[str], typer.Option(
    "--extractor", help="Feature extractor (default: the dataset's own when it has one, else handcrafted).")]


class Units(str, Enum):
    """The units a folder of meshes may be in (scout.catalog.mesh_io.UNIT_TO_METRES)."""

    mm = "mm"
    cm = "cm"
    m = "m"
    inch = "in"


class OutputFormat(str, Enum):
    table = "table"
    csv = "csv"
    json = "json"


Format = Annotated[OutputFormat, typer.Option("--format", help="table | csv | json (tables never cut a cell).")]


def split_list(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def parse_seeds(text: str) -> list[int]:
    """'50-199' or '50,51' or '1-3,7' as a list of seeds."""
    seeds: list[int] = []
    for part in split_list(text):
        lo, _, hi = part.partition("-")
        try:
            first, last = int(lo), int(hi) if hi else int(lo)
        except ValueError:
            raise typer.BadParameter(f"{part!r} is not a seed or a range like 50-199", param_hint="--seeds") from None
        if last < first:
            raise typer.BadParameter(f"{part!r} is an empty range; write LOW-HIGH, e.g. 50-199", param_hint="--seeds")
        seeds += list(range(first, last + 1))
    if not seeds:
        raise typer.BadParameter(f"{text!r} names no seed; write e.g. 50-199 or 50,51", param_hint="--seeds")
    return seeds


def parse_routers(text: str) -> list[str]:
    """'all' (every router the evaluation knows) or a comma-separated list."""
    from flows.evaluate import ALL_ROUTERS

    return list(ALL_ROUTERS) if text == "all" else split_list(text)
