"""The environment a scout flow run gets: offline Prefect settings, its Prefect API, its Dask cluster.

One run uses one Prefect API server: the user's ``PREFECT_API_URL`` if set, otherwise one loopback
server that scout starts in the flow process and whose URL every Dask worker inherits (Prefect's
default ephemeral mode would start a server inside every worker process: STACK.md measured 37 s for
8 trivial tasks that way).
"""

from __future__ import annotations

import functools
import os
import warnings
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from scout.atomic import check_writable, ensure_dir
from scout.errors import ScoutError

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


def configure_environment(data_dir: Path) -> None:
    """Offline Prefect settings and a Prefect home inside the data directory (set before importing prefect).

    It creates nothing: every command calls it, and the read-only ones (`sql`, `status`) must not make a data
    directory; the runs that write create what they need (writer_session, prefect_api)."""
    for key, value in OFFLINE_ENV.items():
        os.environ.setdefault(key, value)
    home = data_dir / "prefect"
    os.environ.setdefault("PREFECT_HOME", str(home))
    # Prefect tries to make its home when imported and warns when the data directory does not exist yet (every
    # first run of a fresh one): the runs that write make it before Prefect writes anything there.
    warnings.filterwarnings("ignore", message="Failed to create the Prefect home directory", category=UserWarning)
    os.environ.setdefault("PREFECT_RESULTS_LOCAL_STORAGE_PATH", str(home / "results"))
    if "dask" in sys.modules:  # dask reads DASK_* variables on import: one imported before these must reread them
        import dask.config
        dask.config.refresh()


# a loaded 2-core machine needed more than Prefect's default 120 s
SERVER_START_TIMEOUT_S = 600


class PrefectServerError(ScoutError):
    """The loopback Prefect API server did not start."""


@contextmanager
def writer_session(data_dir: Path) -> Iterator[None]:
    """What every run that writes a data directory holds, from before Prefect or Dask start to its end: its
    folders checked writable (a read-only folder or a full disk stops it here, naming the path, not after the
    whole stage ran), scout's writer lock (a second run waits, then stops naming the first), and at the end every
    row staged while another process held the warehouse stored (or a clear stop saying how to resume)."""
    from warehouse import Warehouse
    from warehouse.locks import WriterLock

    data_dir = Path(data_dir).resolve()
    for folder in (data_dir, data_dir / "artifacts", Path(os.environ.get("PREFECT_HOME", data_dir / "prefect"))):
        check_writable(folder)
    with WriterLock(data_dir):
        yield
        if (data_dir / "warehouse.duckdb").exists():
            Warehouse(data_dir, read_only=True).store_staged()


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
    ensure_dir(Path(os.environ["PREFECT_HOME"]))
    from prefect.settings import PREFECT_API_URL, temporary_settings

    server = launch_loopback_server()  # its process boots while the caller starts the Dask cluster
    url = server.api_url

    answered = []

    def ready() -> str:
        wait_until_up(server, SERVER_START_TIMEOUT_S)
        answered.append(True)
        return url

    os.environ["PREFECT_API_URL"] = url  # inherited by Dask worker processes started below
    try:
        with temporary_settings(updates={PREFECT_API_URL: url}):
            yield ready
    finally:
        os.environ.pop("PREFECT_API_URL", None)
        if answered:  # logs queued for a server that never answered cannot be sent
            flush_api_logs()
        server.stop()


def launch_loopback_server():
    """Start the loopback server's process from this thread (its parent-death signal follows the thread that
    started it, so not from a helper thread) without waiting for it to answer."""
    import atexit

    server = loopback_server()
    server.port = server.find_available_port()
    server.running = True
    server.server_process = server._run_uvicorn_command()  # what SubprocessASGIServer.start does before it polls
    atexit.register(server.stop)
    return server


def wait_until_up(server, timeout_s: float) -> None:
    """Poll the server's health route until it answers (as SubprocessASGIServer.start does), or stop clearly."""
    import httpx

    deadline = time.monotonic() + timeout_s
    with httpx.Client() as client:
        while time.monotonic() < deadline:
            if (code := server.server_process.poll()) is not None:
                raise PrefectServerError(
                    f"the Prefect API server scout starts on {server.api_url} exited with code {code} before it "
                    "answered (code 3: its port was taken meanwhile); run the command again")
            try:
                if client.get(f"{server.api_url}/health").status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
    raise PrefectServerError(
        f"the Prefect API server scout starts on 127.0.0.1 did not answer within {timeout_s:.0f} s; the machine may "
        "be overloaded: run again, or start one yourself (`prefect server start --host 127.0.0.1`) and export "
        "PREFECT_API_URL")


# Run first in a child, then exec'd into its real command: Linux sends the child SIGTERM when the thread that started
# it dies (PR_SET_PDEATHSIG = 1 survives exec), and a child whose parent is already gone exits at once.
_DIE_WITH_PARENT = ("import ctypes, os, signal, sys; ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM); "
                    "os.getppid() == int(sys.argv[1]) or sys.exit(0); os.execv(sys.argv[2], sys.argv[2:])")


def dying_with_parent(argv: list[str]) -> list[str]:
    """``argv`` started so that its process dies with this one, kill -9 included (Linux; elsewhere unchanged)."""
    if not sys.platform.startswith("linux"):
        return argv
    return [sys.executable, "-c", _DIE_WITH_PARENT, str(os.getpid()), *argv]


class _SubprocessDyingWithParent:
    """The subprocess module as Prefect's server module sees it while it starts uvicorn: its Popen's child dies with
    this process. Only that module's name is rebound, for that one call; the subprocess module itself is untouched."""

    def __getattr__(self, name: str):
        import subprocess

        return getattr(subprocess, name)

    @staticmethod
    def Popen(args: list[str], **kwargs):  # noqa: N802 (the name Prefect calls)
        import subprocess

        return subprocess.Popen(dying_with_parent(list(args)), **kwargs)


def loopback_server():
    """Prefect's SubprocessASGIServer whose uvicorn process dies with this process: a kill -9 of the CLI would
    otherwise leave the server running. (The parent-death signal follows the thread that entered prefect_api.)"""
    return _loopback_server_class()()


@functools.cache
def _loopback_server_class() -> type:
    from prefect.server.api import server as prefect_server

    class LoopbackServer(prefect_server.SubprocessASGIServer):
        _instances: dict = {}  # its own, so Prefect's ephemeral server never stands in for it

        def _run_uvicorn_command(self):
            module = prefect_server.subprocess
            prefect_server.subprocess = _SubprocessDyingWithParent()
            try:
                return super()._run_uvicorn_command()
            finally:
                prefect_server.subprocess = module

    return LoopbackServer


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
            "scheduler_kwargs": {"dashboard_address": "127.0.0.1:0"}}  # ":0" listened on every interface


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
