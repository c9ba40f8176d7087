"""Run flows once: one Prefect API and one Dask cluster (local, or --dask-address) for the whole run.

A flow that fails with one of scout's own errors (bad input, missing data) is reported once, by the CLI's
one line: Prefect's console would otherwise print the same error with its traceback first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

from flows.environment import configure_environment, dask_task_runner, prefect_api, writer_session
from tasks.console import quiet_expected_failures


def run_flows(data_dir: Path, stages: Sequence[tuple[Callable[..., Any], dict]], dask_address: str | None = None,
              workers: int = 2) -> list[Any]:
    """Run each (flow, parameters) in order on one Prefect API and one Dask cluster; return their results."""
    from flows.pipeline import shared_cluster

    configure_environment(data_dir)
    quiet_expected_failures()
    with writer_session(data_dir), prefect_api(data_dir), shared_cluster(dask_address, workers) as address:
        return [flow_fn.with_options(task_runner=dask_task_runner(address=address))(data_dir=str(data_dir), **params)
                for flow_fn, params in stages]


def run_flow(flow_fn: Callable[..., Any], data_dir: Path, dask_address: str | None = None, workers: int = 2,
             **params: Any) -> Any:
    """Run one flow (see run_flows)."""
    return run_flows(data_dir, [(flow_fn, params)], dask_address, workers)[0]
