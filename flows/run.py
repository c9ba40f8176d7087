"""Run a flow once: one Prefect API for the run and a Dask task runner (local cluster or --dask-address)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from flows.environment import configure_environment, dask_task_runner, prefect_api, writer_session


def run_flow(flow_fn: Callable[..., Any], data_dir: Path, dask_address: str | None = None, workers: int = 2,
             **params: Any) -> Any:
    configure_environment(data_dir)
    with writer_session(data_dir), prefect_api(data_dir):
        runner = dask_task_runner(address=dask_address, workers=workers)
        return flow_fn.with_options(task_runner=runner)(data_dir=str(data_dir), **params)
