"""The `scout` app: every command group on one typer app, and the one place where errors are handled."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Optional

import typer
from typer._click.exceptions import NoArgsIsHelpError  # typer 0.29 vendors click; not re-exported

from cli import datasets, experiment, grasp, io, models, pipeline, query, report, route, serve, stages
from cli import grasp_experiments  # noqa: F401 (adds `experiment grasp` and `experiment pick` to the group)
from cli.context import err, print_error, set_data_dir


class ShutdownNoiseFilter(logging.Filter):
    """Drops Dask's "Worker process still alive after 4.0 seconds, killing" from a closing LocalCluster (a slow
    worker exit on a busy machine): printed after the run's last line, with nothing for the user to do."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Worker process still alive after")


logging.getLogger("distributed.nanny").addFilter(ShutdownNoiseFilter())

app = typer.Typer(help="scout: which 3D reconstruction model should a robot run on this image, under these costs?",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


@app.callback()
def main(data_dir: Optional[Path] = typer.Option(
        None, "--data-dir", envvar="SCOUT_DATA_DIR", help="Data directory (warehouse.duckdb + artifacts/).")) -> None:
    set_data_dir(data_dir)


for group in (datasets, stages, pipeline, models, query, route, io, serve, report, grasp, experiment):
    app.add_typer(group.app)  # nameless: its commands and sub-groups join the top level

INTERRUPTED = ("[yellow]interrupted[/yellow]: every task that finished is stored; run the same command again "
               "to resume with what is missing")


def run(argv: list[str] | None = None) -> None:
    """Console entry point. scout's own errors (bad input, missing warehouse or weights) and usage errors print as
    one red line naming what to do, with exit status 2; a stage whose tasks failed exits with 1."""
    from scout.errors import ScoutError

    try:
        code = app(args=argv, prog_name="scout", standalone_mode=False)
    except NoArgsIsHelpError as exc:
        exc.show()  # the help text, as `--help` prints it
        raise SystemExit(2) from None
    except typer.TyperException as exc:  # usage errors: unknown command, missing or invalid option
        ctx = getattr(exc, "ctx", None)
        print_error(exc.format_message() + (f" (see `{ctx.command_path} --help`)" if ctx is not None else ""))
        raise SystemExit(exc.exit_code) from None
    except ScoutError as exc:
        print_error(str(exc))
        raise SystemExit(2) from None
    except (typer.Abort, KeyboardInterrupt):
        code = 130
    if code == 130:
        err.print(INTERRUPTED)
    raise SystemExit(code if isinstance(code, int) else 0)
