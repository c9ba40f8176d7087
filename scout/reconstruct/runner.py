"""Run model calls in an isolated model process, so a model that hangs, crashes, floods its output or eats the
machine's memory is killed and recorded as a failure without taking the caller (a Dask worker) down.

``IsolatedModelWorker`` keeps one model process (``python -m scout.reconstruct.serve``, a plain subprocess that
daemonic Dask workers may start) alive across many calls and batches, and starts a fresh one after a timeout
or crash; ``run_isolated`` is the one-call form. Calls name the model's source (scout.reconstruct.registry
.ModelSource), so the model process needs no registry of its own. While a model runs, this side samples the
memory of the model's whole process tree (an external command included) and the GPU memory of its processes
where NVML sees a GPU; a tree over ``memory_limit_mb`` is killed.
"""

from __future__ import annotations

import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh

from scout.atomic import fsync_dir, write_bytes_atomic
from scout.errors import InvalidInputError, ScoutError
from scout.reconstruct.contract import Model, ViewInput, ViewInvariantModel, ViewpointModel
from scout.reconstruct.frames import FrameDecoder, FrameError, encode_frame
from scout.reconstruct.mesh_checks import check_output_mesh
from scout.reconstruct.output_tail import OutputTail
from scout.reconstruct.process_tree import GpuMemoryProbe, TreeSampler, kill_tree
from scout.reconstruct.registry import ModelSource, ModelSourceError, get_model, model_source

Status = Literal["ok", "failed", "timeout"]
SAMPLE_S = 0.025  # memory sampling period while a model runs
# a model process is replaced after this many calls: in the 78-scan soak each worker's grew ~300 MB over 7,215
# calls, and a fresh start costs about a second plus the model's imports
MAX_CALLS_PER_PROCESS = 1000


@dataclass(frozen=True)
class ObjectMesh:
    """A view-invariant model's input by its files: the object's mesh (and texture) as the catalog stores it."""

    mesh_uri: str
    texture_uri: str | None = None
    units: str = "m"


Payload = ViewInput | trimesh.Trimesh | ObjectMesh | str | Path


@dataclass(frozen=True)
class RunResult:
    """Outcome of one isolated model call. ``peak_mem_mb``: the model's process tree, None when unmeasured;
    ``peak_gpu_mem_mb``: its processes' GPU memory, None where no GPU is visible (never 0 for "unknown")."""

    status: Status
    error: str | None
    wall_s: float
    peak_mem_mb: float | None
    peak_gpu_mem_mb: float | None = None


def load_payload(payload: Payload | dict[str, Any]) -> ViewInput | trimesh.Trimesh:
    """The model input a payload stands for: a ViewInput, a mesh, an ObjectMesh, the path of a ``.npz`` view or
    of a mesh file, or the message ``payload_message`` made of one."""
    if isinstance(payload, dict):
        if "view_npz" in payload:
            payload = Path(payload["view_npz"])
        elif "object" in payload:
            payload = ObjectMesh(**payload["object"])
        else:
            payload = Path(payload["mesh_file"])
    if isinstance(payload, (ViewInput, trimesh.Trimesh)):
        return payload
    from scout.catalog.mesh_io import load_object_mesh, path_to_uri, read_mesh_file

    if isinstance(payload, ObjectMesh):
        return load_object_mesh(payload.mesh_uri, payload.texture_uri, payload.units)
    path = Path(str(payload).removeprefix("file://"))
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as arrays:
            return ViewInput.from_arrays({key: arrays[key] for key in arrays.files})
    if path.suffix == ".glb":  # a mesh handed over by payload_message, textures included, as it was
        return read_mesh_file(path)
    return load_object_mesh(path_to_uri(path))


def payload_message(payload: Payload, folder: Path) -> dict[str, Any]:
    """What the model process is told to read: files only (a view as .npz, a mesh as .glb), never pickles."""
    if isinstance(payload, ViewInput):
        path = folder / "view.npz"
        np.savez(path, **payload.to_arrays())
        return {"view_npz": str(path)}
    if isinstance(payload, trimesh.Trimesh):
        path = folder / "mesh.glb"
        payload.export(path)
        return {"mesh_file": str(path)}
    if isinstance(payload, ObjectMesh):
        return {"object": {"mesh_uri": payload.mesh_uri, "texture_uri": payload.texture_uri, "units": payload.units}}
    path = str(payload).removeprefix("file://")
    return {"view_npz": path} if path.endswith(".npz") else {"mesh_file": path}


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


class ModelWorkerError(ScoutError):
    """The isolated model process itself could not start (not a model's failure: retry the task)."""


class _Ended(Exception):
    """The model process closed its answers (it died) or sent something that is not a frame."""


class _OverMemory(Exception):
    def __init__(self, mb: float) -> None:
        self.mb = mb


_GPU: list[GpuMemoryProbe | None] = []  # opened once per process: NVML start-up is not free


def _gpu_probe() -> GpuMemoryProbe | None:
    if not _GPU:
        _GPU.append(GpuMemoryProbe.open())
    return _GPU[0]


def _child_environment() -> dict[str, str]:
    """This process's environment, with its import path, so the model process imports what this one can."""
    paths = [os.getcwd() if p == "" else p for p in sys.path]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}


class IsolatedModelWorker:
    """A long-lived model process that runs model calls one at a time, restarted after a timeout or crash, and
    replaced after ``max_calls`` calls (None: never).

    Use as a context manager; ``threads`` caps the process's BLAS/OpenMP threads (None leaves them be);
    ``memory_limit_mb`` kills a call whose process tree grows past it (a failed row). Time limits count from
    the moment the model is loaded, so neither start-up nor a model module's first import eats into a model's
    ``timeout_s``; loading has its own ``load_timeout_s``.
    """

    def __init__(self, threads: int | None = None, startup_timeout_s: float = 300.0, load_timeout_s: float = 300.0,
                 memory_limit_mb: float | None = None, max_calls: int | None = MAX_CALLS_PER_PROCESS) -> None:
        if max_calls is not None and max_calls < 1:
            raise InvalidInputError(f"max_calls must be at least 1 (or None), got {max_calls}")
        self._threads = threads
        self._max_calls = max_calls
        self._calls = 0  # calls the current model process has taken
        self._startup_timeout_s = startup_timeout_s
        self._load_timeout_s = load_timeout_s
        self.memory_limit_mb = memory_limit_mb
        self._process: subprocess.Popen | None = None
        self._output: OutputTail | None = None
        self._decoder = FrameDecoder()
        self._pending: list[dict[str, Any]] = []
        self._sampler: TreeSampler | None = None
        self.starts = 0  # how many model processes this worker has started (tests, benchmarks)

    def __enter__(self) -> "IsolatedModelWorker":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def pid(self) -> int | None:
        """The model process's id while one runs."""
        return self._process.pid if self._process is not None and self._process.poll() is None else None

    def _ensure_started(self) -> None:
        if self.pid is not None:
            return
        self._stop()
        argv = [sys.executable, "-m", "scout.reconstruct.serve", "--parent", str(os.getpid())]
        argv += ["--threads", str(self._threads)] if self._threads is not None else []
        self._process = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         env=_child_environment(), start_new_session=True)
        self.starts += 1
        self._calls = 0
        self._output = OutputTail(self._process.stderr, name="model-process-output")
        self._decoder, self._pending = FrameDecoder(), []
        self._sampler = TreeSampler(self._process.pid, _gpu_probe())
        try:
            ready = self._receive(self._startup_timeout_s)
        except _Ended:
            ready = None
        if ready is None or ready.get("event") != "ready":
            detail = self._exit_text()
            self._stop()
            raise ModelWorkerError(f"the model process did not start within {self._startup_timeout_s:g} s "
                                   f"({detail}); check that `{sys.executable} -m scout.reconstruct.serve` runs "
                                   f"and that the machine is not out of memory")

    def _receive(self, timeout: float, sample: bool = False) -> dict[str, Any] | None:
        """The next answer within ``timeout`` s (None if none came), sampling the tree's memory meanwhile."""
        assert self._process is not None and self._process.stdout is not None
        fd = self._process.stdout.fileno()
        deadline = time.monotonic() + timeout
        while not self._pending:
            if sample and self._sampler is not None:
                now = self._sampler.sample()
                if self.memory_limit_mb is not None and now > self.memory_limit_mb:
                    raise _OverMemory(now)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            readable, _, _ = select.select([fd], [], [], min(SAMPLE_S, remaining) if sample else remaining)
            if not readable:
                continue
            data = os.read(fd, 65536)
            if not data:
                raise _Ended
            try:
                self._pending += self._decoder.feed(data)
            except FrameError as exc:
                raise _Ended from exc
        return self._pending.pop(0)

    def _send(self, message: dict[str, Any]) -> None:
        assert self._process is not None and self._process.stdin is not None
        try:
            self._process.stdin.write(encode_frame(message))
            self._process.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise _Ended from exc

    def _exit_text(self) -> str:
        process = self._process
        if process is None:
            return "exit status unknown"
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            return "still running"
        return _describe_exit(process.returncode)

    def _stop(self) -> None:
        """Kill the model process and everything it started; reap it."""
        if self._process is not None:
            if self._process.poll() is None:
                kill_tree(self._process.pid)
            self._process.wait(timeout=10.0)
            for stream in (self._process.stdin, self._process.stdout):
                if stream is not None:
                    try:
                        stream.close()
                    except OSError:
                        pass
            if self._output is not None:
                self._output.join(timeout=2.0)
            self._process = None

    def close(self) -> None:
        """Let the model process exit (closing its stdin ends its loop), then reap it."""
        if self._process is not None and self._process.stdin is not None:
            try:
                self._process.stdin.close()
                self._process.wait(timeout=2.0)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._stop()

    def run(self, model_name: str, payload: Payload, out_path: Path, timeout_s: float | None = None,
            seed: int = 0, source: ModelSource | None = None) -> RunResult:
        """Run one model call with a wall-clock limit (None: the model's declared ``timeout_s``). Without
        ``source`` the model is looked up in this process's registry; with it (a planned cell's), it need not be
        registered here. A source the model process cannot use raises ModelSourceError (not a model failure)."""
        if source is None or timeout_s is None:
            spec = get_model(model_name).spec
            timeout_s = spec.timeout_s if timeout_s is None else timeout_s
        if source is None:
            source = model_source(model_name)
            if source is None:
                raise InvalidInputError(f"model {model_name!r} was registered from a factory a model process "
                                        f"cannot import (lambda or closure); register a module-level factory")
        with tempfile.TemporaryDirectory(prefix="scout-call-") as tmp:
            request = {"model": model_name, "source": source.to_json(), "payload": payload_message(payload, Path(tmp)),
                       "out": str(out_path), "seed": int(seed)}
            return self._call(model_name, request, float(timeout_s))

    def _call(self, name: str, request: dict[str, Any], limit: float) -> RunResult:
        if self._max_calls is not None and self._calls >= self._max_calls:
            self.close()  # what a process keeps between calls (allocator arenas, caches) ends with it
        self._ensure_started()
        self._calls += 1
        assert self._output is not None and self._sampler is not None
        mark = self._output.mark()
        start = time.perf_counter()
        try:
            self._send(request)
            answer = self._receive(self._load_timeout_s)
            if answer is None:
                return self._kill(f"model {name!r} did not load within {self._load_timeout_s:g} s and was killed",
                                  start)
            if answer["event"] == "source_error":
                raise ModelSourceError(answer["error"])
            if answer["event"] == "loaded":
                base_mb = answer.get("rss_mb")
                self._sampler.reset()
                start = time.perf_counter()
                answer = self._receive(limit, sample=True)
                if answer is None:
                    return self._kill(f"model {name!r} exceeded its {limit:g} s limit and was killed; output tail: "
                                      f"{self._output.text(mark)}", start)
                return RunResult(answer["status"], answer["error"], float(answer["wall_s"]),
                                 self._peak_mb(answer, base_mb), self._gpu_mb(answer))
            return RunResult(answer["status"], answer["error"], float(answer["wall_s"]), None)
        except _OverMemory as over:
            return self._kill(f"model {name!r} grew to {over.mb:.0f} MB, over the memory limit of "
                              f"{self.memory_limit_mb:g} MB, and was killed", start, status="failed")
        except _Ended:
            how = self._exit_text()
            self._stop()
            hint = " (SIGKILL: the machine may have run out of memory)" if "SIGKILL" in how else ""
            return RunResult("failed", f"model {name!r} crashed the model process ({how}){hint}; output tail: "
                             f"{self._output.text(mark)}", time.perf_counter() - start,
                             self._sampler.peak_rss_mb or None, self._sampler.peak_gpu_mb)

    def _peak_mb(self, answer: dict[str, Any], base_mb: float | None) -> float | None:
        """The tree's peak: what was sampled here, the model process's own exact peak, and its base plus the
        largest finished command's exact peak (a command shorter than a sampling period is seen there)."""
        assert self._sampler is not None
        command = answer.get("command_peak_mb")
        readings = [self._sampler.peak_rss_mb or None, answer.get("self_peak_mb"),
                    base_mb + command if base_mb is not None and command is not None else None]
        known = [r for r in readings if r is not None and math.isfinite(r)]
        return max(known) if known else None

    def _gpu_mb(self, answer: dict[str, Any]) -> float | None:
        assert self._sampler is not None
        readings = [r for r in (self._sampler.peak_gpu_mb, answer.get("torch_gpu_peak_mb")) if r is not None]
        return max(readings) if readings else None

    def _kill(self, error: str, start: float, status: Status = "timeout") -> RunResult:
        """A killed call's result: the peaks seen so far, then the process tree is killed (the next call starts
        a fresh one)."""
        assert self._sampler is not None
        if self.pid is not None:
            self._sampler.sample()
        peak, gpu = self._sampler.peak_rss_mb or None, self._sampler.peak_gpu_mb
        self._stop()
        return RunResult(status, error, time.perf_counter() - start, peak, gpu)


def _describe_exit(exitcode: int | None) -> str:
    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        return f"killed by signal {signal.Signals(-exitcode).name}"
    return f"exit code {exitcode}"


def run_isolated(model_name: str, payload: Payload, out_path: Path, timeout_s: float | None = None,
                 seed: int = 0) -> RunResult:
    """One model call in a fresh model process (for many calls, reuse an IsolatedModelWorker)."""
    with IsolatedModelWorker() as worker:
        return worker.run(model_name, payload, out_path, timeout_s, seed)
