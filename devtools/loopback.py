"""A loopback Dask cluster of real processes (`dask scheduler` + `dask worker`, each in its own process group),
for the distributed test and the pipeline benchmark: the multi-machine layout of deploy/dask on one host."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from flows.environment import OFFLINE_ENV

REPO = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).parent / "dask")
START_TIMEOUT_S = 180


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    """Terminate a process group we started (kill it if it lingers) and reap it."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=20)


class DaskProcessCluster:
    """A `dask scheduler` and `dask worker` processes on loopback, each in its own process group."""

    def __init__(self, log_dir: Path, workers: int = 2):
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.log_dir = log_dir
        self.env = {**os.environ, **OFFLINE_ENV}  # PREFECT_API_URL of the test session's server included
        self.env["LP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // max(1, workers)))  # as local_cluster_kwargs
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []

    def _spawn(self, args: list[str], log_name: str, env: dict[str, str] | None = None) -> subprocess.Popen:
        log = open(self.log_dir / log_name, "wb")
        return subprocess.Popen([DASK, *args], cwd=REPO, env={**self.env, **(env or {})}, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)

    def start_scheduler(self) -> None:
        self.scheduler = self._spawn(["scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                      "--no-dashboard"], "scheduler.log")

    def start_worker(self, resources: dict[str, float] | None = None, env: dict[str, str] | None = None
                     ) -> subprocess.Popen:
        """One `dask worker` process (``resources`` as its --resources; ``env`` added to its environment)."""
        args = ["worker", self.address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"]
        if resources:
            args += ["--resources", ",".join(f"{k}={v:g}" for k, v in resources.items())]
        proc = self._spawn(args, f"worker-{len(self.workers)}.log", env)
        self.workers.append(proc)
        return proc

    def logs(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-2000:]}" for p in sorted(self.log_dir.glob("*.log")))

    def wait_for_workers(self, n: int, timeout: float = START_TIMEOUT_S) -> None:
        from distributed import Client
        deadline = time.monotonic() + timeout
        while True:  # the scheduler may not listen yet
            try:
                with Client(self.address, timeout=10) as client:
                    client.wait_for_workers(n, timeout=max(1.0, deadline - time.monotonic()))
                    return
            except OSError:
                if time.monotonic() > deadline:
                    raise AssertionError(f"{n} Dask workers not up in {timeout} s\n{self.logs()}") from None
                time.sleep(1)

    def close(self) -> None:
        for proc in self.workers + ([self.scheduler] if self.scheduler else []):
            stop(proc)


@contextmanager
def dask_processes(log_dir: Path, workers: int = 2) -> Iterator[DaskProcessCluster]:
    cluster = DaskProcessCluster(log_dir, workers)
    try:
        cluster.start_scheduler()
        for _ in range(workers):
            cluster.start_worker()
        cluster.wait_for_workers(workers)
        yield cluster
    finally:
        cluster.close()
