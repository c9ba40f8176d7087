"""Run model calls in an isolated child process, so a model that hangs or crashes is killed at its
timeout and recorded as a failure without taking the caller (a Dask worker) down.

``IsolatedModelWorker`` keeps one child alive across many calls (a child's start-up, importing numpy,
trimesh and open3d, costs about a second) and starts a fresh one after a timeout or crash;
``run_isolated`` is the one-call form. The child rebuilds each model from its registry factory
reference, validates the output with ``check_output_mesh`` and writes it atomically as PLY.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from scout.atomic import fsync_dir, write_bytes_atomic
from scout.errors import InvalidInputError, ScoutError
from scout.reconstruct.contract import Model, ViewInput, ViewInvariantModel, ViewpointModel
from scout.reconstruct.mesh_checks import check_output_mesh
from scout.reconstruct.registry import get_model, load_factory, model_source, models_from_factory

Payload = ViewInput | trimesh.Trimesh | str | Path
Status = Literal["ok", "failed", "timeout"]


@dataclass(frozen=True)
class RunResult:
    """Outcome of one isolated model call; ``peak_mem_mb`` is NaN when the child died before reporting it."""

    status: Status
    error: str | None
    wall_s: float
    peak_mem_mb: float


def load_payload(payload: Payload) -> ViewInput | trimesh.Trimesh:
    """The model input a payload stands for: a ViewInput, a mesh, or the path of a ``.npz`` view or mesh file."""
    if isinstance(payload, (ViewInput, trimesh.Trimesh)):
        return payload
    path = Path(str(payload).removeprefix("file://"))
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as arrays:
            return ViewInput.from_arrays({key: arrays[key] for key in arrays.files})
    from scout.catalog.mesh_io import load_object_mesh, path_to_uri

    return load_object_mesh(path_to_uri(path))


def call_model(model: Model, payload: Payload, seed: int = 0) -> trimesh.Trimesh:
    """Run ``model`` on its kind of input after checking it has the inputs the spec declares; validate the mesh."""
    data = load_payload(payload)
    if isinstance(model, ViewpointModel):
        if not isinstance(data, ViewInput):
            raise InvalidInputError(f"model {model.spec.name!r} is viewpoint-dependent and needs a ViewInput "
                                    f"(or .npz view), got {type(data).__name__}")
        data.require(model.spec.name, *(name for name in ("depth", "mask") if name in model.spec.inputs))
        mesh = model.reconstruct(data, seed=seed)
    elif isinstance(model, ViewInvariantModel):
        if not isinstance(data, trimesh.Trimesh):
            raise InvalidInputError(f"model {model.spec.name!r} is view-invariant and needs the object mesh "
                                    f"(or its file), got {type(data).__name__}")
        mesh = model.reconstruct_object(data, seed=seed)
    else:
        raise InvalidInputError(f"{type(model).__name__} is neither a ViewpointModel nor a ViewInvariantModel")
    return check_output_mesh(mesh)


def write_mesh_atomic(mesh: trimesh.Trimesh, out_path: Path) -> None:
    """Write ``mesh`` as binary PLY atomically (temp name, fsync, rename), so readers never see half a file."""
    out_path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out_path, trimesh.exchange.ply.export_ply(mesh, encoding="binary"))
    fsync_dir(out_path.parent)


def _peak_rss_mb(pid: int | str = "self") -> float:
    """Peak resident memory (VmHWM) of a live process in MiB, NaN if unreadable."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def _reset_peak_rss() -> None:
    """Reset this process's VmHWM (Linux clear_refs 5) so the next reading is the peak of one call."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
    except OSError:
        pass  # no reset available: readings are the lifetime peak, an upper bound


def _error_text(exc: BaseException) -> str:
    return traceback.format_exception_only(exc)[-1].strip()


def _child_main(conn: Connection, threads: int | None) -> None:
    """Child loop: say ready, then per request (model, source, payload, out_path, seed) say when the model
    is loaded and answer with the call's outcome, until the pipe closes."""
    os.setsid()  # own process group, so the parent can kill whatever the model starts too
    if threads is not None:
        from threadpoolctl import threadpool_limits

        os.environ["OMP_NUM_THREADS"] = str(threads)  # for OpenMP libraries a model imports later (open3d)
        threadpool_limits(threads)  # for the BLAS and OpenMP already loaded (numpy, scipy)
    conn.send(("ready",))
    models: dict[str, Model] = {}
    while True:
        try:
            name, source, payload, out_path, seed = conn.recv()
        except EOFError:
            return
        try:
            if name not in models:
                models.update({m.spec.name: m for m in models_from_factory(load_factory(source), source)})
            if name not in models:
                raise InvalidInputError(f"factory {source} made no model named {name!r}")
        except BaseException as exc:  # a model that cannot even load is that model's failure
            conn.send(("failed", _error_text(exc), 0.0, _peak_rss_mb()))
            continue
        conn.send(("loaded",))
        _reset_peak_rss()
        start = time.perf_counter()
        try:
            mesh = call_model(models[name], payload, seed)
            wall_s = time.perf_counter() - start
            write_mesh_atomic(mesh, Path(out_path))
            reply = ("ok", None, wall_s, _peak_rss_mb())
        except BaseException as exc:  # a model's failure of any kind is a result, not the child's end
            reply = ("failed", _error_text(exc), time.perf_counter() - start, _peak_rss_mb())
        conn.send(reply)


class ModelWorkerError(ScoutError):
    """The isolated worker process itself could not start (not a model's failure: retry the task)."""


class IsolatedModelWorker:
    """A long-lived child process that runs model calls one at a time, restarted after a timeout or crash.

    Use as a context manager; ``threads`` caps the child's BLAS/OpenMP threads (None leaves them be).
    Time limits count from the moment the model is loaded in the child, so neither the child's start-up
    nor a model module's first import eats into a model's ``timeout_s``; loading has its own
    ``load_timeout_s``.
    """

    def __init__(self, threads: int | None = None, start_method: str = "spawn",
                 startup_timeout_s: float = 300.0, load_timeout_s: float = 300.0) -> None:
        self._context = multiprocessing.get_context(start_method)
        self._threads = threads
        self._startup_timeout_s = startup_timeout_s
        self._load_timeout_s = load_timeout_s
        self._process: multiprocessing.process.BaseProcess | None = None
        self._conn: Connection | None = None

    def __enter__(self) -> "IsolatedModelWorker":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _ensure_started(self) -> Connection:
        if self._process is not None and self._process.is_alive() and self._conn is not None:
            return self._conn
        self._stop()
        parent_conn, child_conn = self._context.Pipe(duplex=True)
        self._process = self._context.Process(target=_child_main, args=(child_conn, self._threads),
                                              name="scout-model-worker", daemon=True)
        self._process.start()
        child_conn.close()
        self._conn = parent_conn
        try:
            ready = parent_conn.poll(self._startup_timeout_s) and parent_conn.recv() == ("ready",)
        except (EOFError, OSError):
            ready = False
        if not ready:
            exitcode = self._process.exitcode
            self._stop()
            raise ModelWorkerError(f"the model worker process did not start within {self._startup_timeout_s:g} s "
                                   f"({_describe_exit(exitcode)}); check that scout imports in a fresh "
                                   f"interpreter and that the machine is not out of memory")
        return parent_conn

    def _stop(self) -> None:
        """Kill the child and its process group; reap it."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._process is not None:
            if self._process.is_alive():
                try:
                    os.killpg(self._process.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    self._process.kill()
            self._process.join(timeout=5.0)
            self._process = None

    def close(self) -> None:
        """Let the child exit (closing the pipe ends its loop), then reap it."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._process is not None:
            self._process.join(timeout=2.0)
            self._stop()

    def run(self, model_name: str, payload: Payload, out_path: Path, timeout_s: float | None = None,
            seed: int = 0) -> RunResult:
        """Run one model call with a wall-clock limit (None: the model's declared ``timeout_s``)."""
        spec = get_model(model_name).spec
        source = model_source(model_name)
        if source is None:
            raise InvalidInputError(f"model {model_name!r} was registered from a factory a child process "
                                    f"cannot import (lambda or closure); register a module-level factory")
        limit = spec.timeout_s if timeout_s is None else float(timeout_s)
        conn = self._ensure_started()
        start = time.perf_counter()
        try:
            conn.send((model_name, source, payload, str(out_path), int(seed)))
            message = conn.recv() if conn.poll(self._load_timeout_s) else None
            if message is None:
                return self._kill_after(f"model {model_name!r} did not load within {self._load_timeout_s:g} s "
                                        f"and was killed", start)
            if message[0] == "loaded":
                start = time.perf_counter()
                message = conn.recv() if conn.poll(limit) else None
                if message is None:
                    return self._kill_after(f"model {model_name!r} exceeded its {limit:g} s limit and was "
                                            f"killed", start)
        except (EOFError, OSError):  # the child died: report how it ended
            process = self._process
            if process is not None:
                process.join(timeout=5.0)
            self._stop()
            return RunResult("failed", f"model {model_name!r} crashed the worker process "
                             f"({_describe_exit(process.exitcode if process else None)})",
                             time.perf_counter() - start, math.nan)
        status, error, wall_s, peak = message
        return RunResult(status, error, float(wall_s), float(peak))

    def _kill_after(self, error: str, start: float) -> RunResult:
        """Timeout result: read the child's peak memory, then kill it (the next call starts a fresh one)."""
        peak = _peak_rss_mb(self._process.pid) if self._process is not None else math.nan
        self._stop()
        return RunResult("timeout", error, time.perf_counter() - start, peak)


def _describe_exit(exitcode: int | None) -> str:
    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        return f"killed by signal {signal.Signals(-exitcode).name}"
    return f"exit code {exitcode}"


def run_isolated(model_name: str, payload: Payload, out_path: Path, timeout_s: float | None = None,
                 seed: int = 0) -> RunResult:
    """One model call in a fresh child process (for many calls, reuse an IsolatedModelWorker)."""
    with IsolatedModelWorker() as worker:
        return worker.run(model_name, payload, out_path, timeout_s, seed)
