"""Shared fixtures: an isolated data directory per test, offline Prefect settings, EGL rendering."""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("DO_NOT_TRACK", "1")
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# one OpenMP thread, as in a Dask worker (distributed sets it there): open3d's multi-threaded ICP sums in an order
# that varies with the load, and the tests that register in this process compare poses bit for bit
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest


@pytest.fixture
def data_dir(tmp_path):
    path = tmp_path / "scout-data"
    path.mkdir()
    return path


@pytest.fixture(scope="session")
def prefect_server(tmp_path_factory):
    """One loopback Prefect API server for the whole test session (flows and Dask workers share it)."""
    from flows.environment import prefect_api
    with prefect_api(tmp_path_factory.mktemp("prefect")) as url:
        yield url


@pytest.fixture(scope="module")
def warm_services(prefect_server):
    """A warm Prefect API and a 2-worker LocalCluster for one module's CLI subprocesses, as the variables a CLI run
    reads (PREFECT_API_URL, SCOUT_DASK_ADDRESS): each run would otherwise start both (~10-20 s). Its workers get
    the environment a run gives its own (flows.environment.OFFLINE_ENV)."""
    from distributed import LocalCluster

    from flows.environment import OFFLINE_ENV, local_cluster_kwargs

    saved = dict(os.environ)
    os.environ.update({k: v for k, v in OFFLINE_ENV.items() if k not in os.environ})
    try:
        cluster = LocalCluster(**local_cluster_kwargs(2))
    finally:
        os.environ.clear()
        os.environ.update(saved)
    with cluster:
        yield {"PREFECT_API_URL": prefect_server, "SCOUT_DASK_ADDRESS": cluster.scheduler_address}


@pytest.fixture
def scout_cli(capsys):
    """``scout ARGS`` in this process: (exit status, stdout, stderr); os.environ is restored afterwards (the CLI
    sets scout's Prefect and Dask settings in it)."""
    from cli.app import run

    def call(*argv: str) -> tuple[int, str, str]:
        saved = dict(os.environ)
        try:
            with pytest.raises(SystemExit) as stopped:
                run(list(argv))
        finally:
            os.environ.clear()
            os.environ.update(saved)
        out = capsys.readouterr()
        return stopped.value.code or 0, out.out, out.err

    return call
