"""What every command shares: the data directory of this invocation, its warehouse, and the consoles."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.text import Text

# soft_wrap: a message is one line however narrow the terminal (it wraps on screen, not in a pipe or a log)
console = Console(soft_wrap=True)
err = Console(stderr=True, soft_wrap=True)


class State:
    data_dir: Path = Path("scout-data")


def set_data_dir(data_dir: Path | None) -> None:
    """Use ``data_dir`` (default ./scout-data) and its offline Prefect settings (set before Prefect is imported)."""
    from flows.environment import configure_environment
    from scout.errors import InvalidInputError

    State.data_dir = (data_dir or Path("scout-data")).resolve()
    if State.data_dir.exists() and not State.data_dir.is_dir():
        raise InvalidInputError(f"--data-dir {State.data_dir} is a file, not a folder; pass a folder (a new one is "
                                "created) or the folder that holds warehouse.duckdb")
    configure_environment(State.data_dir)


def warehouse(read_only: bool = False):
    from warehouse import Warehouse

    return Warehouse(State.data_dir, read_only=read_only)


def print_error(message: str) -> None:
    """One red line on stderr (not wrapped, and never read as rich markup)."""
    err.print(Text.assemble(("error:", "red"), " ", message))
