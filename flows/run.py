"""Run flows once: one Prefect API and one Dask cluster (local, or --dask-address) for the whole run.

A flow that fails with one of scout's own errors (bad input, missing data) is reported once, by the CLI's
one line: Prefect's console would otherwise print the same error with its traceback first.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from flows.environment import (configure_environment, dask_task_runner, prefect_api_starting, shared_cluster,
                               writer_session)
from tasks.console import quiet_expected_failures


@contextmanager
def run_environment(data_dir: Path, dask_address: str | None = None, workers: int = 2) -> Iterator[str]:
    """One Prefect API and one Dask cluster for a run (yields the scheduler address); the loopback API server starts
    while the cluster does (each takes seconds, 15-28 s for the server on a loaded machine)."""
    with prefect_api_starting(data_dir) as api_ready, shared_cluster(dask_address, workers) as address:
        api_ready()
        yield address


def run_flows(data_dir: Path, stages: Sequence[tuple[Callable[..., Any], dict]], dask_address: str | None = None,
              workers: int = 2) -> list[Any]:
    """Run each (flow, parameters) in order on one Prefect API and one Dask cluster; return their results."""
    configure_environment(data_dir)
    quiet_expected_failures()
    with writer_session(data_dir), run_environment(data_dir, dask_address, workers) as address:
        return [flow_fn.with_options(task_runner=dask_task_runner(address=address))(data_dir=str(data_dir), **params)
                for flow_fn, params in stages]


def run_flow(flow_fn: Callable[..., Any], data_dir: Path, dask_address: str | None = None, workers: int = 2,
             **params: Any) -> Any:
    """Run one flow (see run_flows)."""
    return run_flows(data_dir, [(flow_fn, params)], dask_address, workers)[0]
