"""The environment a scout flow run gets: offline Prefect settings, its Prefect API, its Dask cluster.

One run uses one Prefect API server: the user's ``PREFECT_API_URL`` if set, otherwise one loopback
server that scout starts in the flow process and whose URL every Dask worker inherits (Prefect's
default ephemeral mode would start a server inside every worker process: STACK.md measured 37 s for
8 trivial tasks that way).
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

OFFLINE_ENV = {
    "DO_NOT_TRACK": "1",
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "120",
    "PREFECT_LOGGING_LEVEL": "WARNING",
    "PREFECT_UI_ENABLED": "false",
    "PYOPENGL_PLATFORM": "egl",
    # Model runs are isolated in child processes of the Dask worker (a hung model is killed, the worker
    # lives on); daemonic workers may not have children, so workers run non-daemonic.
    "DASK_DISTRIBUTED__WORKER__DAEMON": "False",
    "DASK_LOGGING__DISTRIBUTED": "warning",
    "OMP_WAIT_POLICY": "PASSIVE",  # open3d's OpenMP threads otherwise spin and starve the other worker
}


API_START_TIMEOUT_S = 600


def configure_environment(data_dir: Path) -> None:
    """Offline Prefect settings and a Prefect home inside the data directory (set before importing prefect)."""
    for key, value in OFFLINE_ENV.items():
        os.environ.setdefault(key, value)
    home = data_dir / "prefect"
    home.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("PREFECT_HOME", str(home))
    os.environ.setdefault("PREFECT_RESULTS_LOCAL_STORAGE_PATH", str(home / "results"))
    if "dask" in sys.modules:  # dask reads DASK_* variables on import: one imported before these must reread them
        import dask.config
        dask.config.refresh()


@contextmanager
def prefect_api(data_dir: Path) -> Iterator[str]:
    """Yield the API URL this run uses, starting (and afterwards stopping) a loopback server if needed."""
    with prefect_api_starting(data_dir) as ready:
        yield ready()


@contextmanager
def prefect_api_starting(data_dir: Path) -> Iterator[Callable[[], str]]:
    """As prefect_api, but yields at once a function that waits for the server and returns its URL. The URL is set
    before the server is up, so processes started meanwhile (the Dask workers) inherit it while it starts."""
    configure_environment(data_dir)
    if os.environ.get("PREFECT_API_URL"):
        url = os.environ["PREFECT_API_URL"]
        yield lambda: url
        return
    from prefect.server.api.server import SubprocessASGIServer
    from prefect.settings import PREFECT_API_URL, temporary_settings

    server = SubprocessASGIServer()
    server.port = server.find_available_port()
    url = server.api_url
    executor = ThreadPoolExecutor(1, thread_name_prefix="prefect-api")
    # Prefect counts only its polling sleeps against the timeout; a loaded 2-core machine needed more than 120
    starting = executor.submit(server.start, API_START_TIMEOUT_S)
    executor.shutdown(wait=False)  # its one thread ends when the start does

    def ready() -> str:
        starting.result()
        if server.api_url != url:  # another process took the port between the check and the bind
            raise RuntimeError(f"the Prefect API server moved from {url} to {server.api_url} while Dask workers "
                               "started with the first; run the command again")
        return url

    os.environ["PREFECT_API_URL"] = url  # inherited by Dask worker processes started below
    try:
        with temporary_settings(updates={PREFECT_API_URL: url}):
            yield ready
    finally:
        os.environ.pop("PREFECT_API_URL", None)
        if starting.done() and starting.exception() is None:
            flush_api_logs()
        else:
            starting.exception()  # wait for a start still under way, so stop() finds its process
        server.stop()


def flush_api_logs() -> None:
    """Send the logs still queued for the API while its server runs (after it stops, Prefect's exit-time flush
    prints "Error logging to API")."""
    from prefect.logging.handlers import APILogWorker

    APILogWorker.drain_all(timeout=5)


def local_cluster_kwargs(workers: int) -> dict:
    """LocalCluster settings: one-thread worker processes on loopback, each with its share of the cores.

    Dask already sets OMP/MKL/OpenBLAS threads to 1 in its workers; Mesa's llvmpipe renderer would still start
    a thread per core in every worker (oversubscribing the machine), so LP_NUM_THREADS gets the share too.
    """
    share = max(1, (os.cpu_count() or 1) // max(1, workers))
    return {"n_workers": workers, "threads_per_worker": 1, "processes": True, "dashboard_address": None,
            "host": "127.0.0.1", "env": {"LP_NUM_THREADS": str(share)},
            # the scheduler's HTTP routes on a free port: its default 8787 warns on stderr when another cluster has it
            "scheduler_kwargs": {"dashboard_address": ":0"}}


def dask_task_runner(address: str | None = None, workers: int = 2):
    """A DaskTaskRunner on ``address`` (an existing scheduler) or on a LocalCluster of worker processes."""
    from prefect_dask import DaskTaskRunner

    if address:
        return DaskTaskRunner(address=address)
    return DaskTaskRunner(cluster_kwargs=local_cluster_kwargs(workers))


@contextmanager
def shared_cluster(address: str | None, workers: int) -> Iterator[str]:
    """One Dask cluster for every stage (a LocalCluster started here unless ``address`` is given)."""
    if address:
        yield address
        return
    from distributed import LocalCluster
    with LocalCluster(**local_cluster_kwargs(workers)) as cluster:
        try:
            yield cluster.scheduler_address
        finally:
            close_workers(cluster)


WORKER_CLOSE_TIMEOUT_S = 60


def close_workers(cluster) -> None:
    """Close the cluster's worker processes with a timeout that suits a loaded machine. Dask's own close gives each
    5 s (4 to exit, then a kill and 5 more to reap it): at load ~30 that raised TimeoutError after every task of a
    run had finished and been stored, failing the command."""
    import logging

    for nanny in list(cluster.workers.values()):
        try:
            cluster.sync(nanny.close, timeout=WORKER_CLOSE_TIMEOUT_S)
        except TimeoutError:  # it was killed; the run's rows are stored: say so and go on
            logging.getLogger("scout").warning("a Dask worker process did not exit %d s after it was asked to",
                                               WORKER_CLOSE_TIMEOUT_S)
