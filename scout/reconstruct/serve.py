"""The isolated model process: ``python -m scout.reconstruct.serve`` runs the model calls its parent
(scout.reconstruct.runner) sends, one at a time, for as long as the parent keeps its stdin open.

Requests and answers are frames (scout.reconstruct.frames) on stdin and on a copy of the original stdout; the
process's own stdout is pointed at stderr first, so whatever a model prints can never corrupt the protocol.
Each model is rebuilt from its source (a factory reference, or a recipe file checked against its sha256) and
kept for later calls; inputs and meshes travel as files, nothing is pickled. A plain subprocess, so daemonic
Dask workers (which may not start multiprocessing children) can run it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, BinaryIO

from scout.reconstruct.contract import ModelTimeoutError
from scout.reconstruct.frames import encode_frame, read_frame
from scout.reconstruct.process_tree import descendants, rss_mb

WATCHDOG_S = 0.5


def _error_text(exc: BaseException) -> str:
    return traceback.format_exception_only(exc)[-1].strip()


def _self_peak_mb() -> float | None:
    """This process's peak resident memory (VmHWM) since the last reset, in MiB."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _reset_self_peak() -> None:
    """Reset VmHWM (Linux clear_refs 5) so the next reading is one call's peak."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
    except OSError:
        pass  # no reset available: readings are the lifetime peak, an upper bound


def _children_peak_mb() -> float:
    """Largest peak resident memory of any finished, reaped descendant (an external command), in MiB."""
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def _torch_gpu_peak_mb(reset: bool) -> float | None:
    """Peak GPU memory torch allocated in this process (None unless a model initialised CUDA through torch)."""
    torch = sys.modules.get("torch")
    if torch is None or not torch.cuda.is_available() or not torch.cuda.is_initialized():
        return None
    devices = range(torch.cuda.device_count())
    if reset:
        for device in devices:
            torch.cuda.reset_peak_memory_stats(device)
        return None
    return sum(torch.cuda.max_memory_allocated(device) for device in devices) / (1024.0 * 1024.0)


def _end_tree(*_: object) -> None:
    """Kill every process this one started (external commands sit in groups of their own), then exit."""
    for pid in descendants(os.getpid()):
        try:
            os.killpg(os.getpgid(pid), signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    os._exit(1)


def _watch_parent(parent: int) -> None:
    """End this process tree when the parent (the Dask worker) is gone, even in the middle of a model call."""
    while True:
        time.sleep(WATCHDOG_S)
        if os.getppid() != parent:
            _end_tree()


class ModelServer:
    """The request loop: build (and keep) models, run calls, answer with outcome and costs."""

    def __init__(self, answers: BinaryIO) -> None:
        self._answers = answers
        self._models: dict[tuple[str, str], Any] = {}

    def send(self, message: dict[str, Any]) -> None:
        self._answers.write(encode_frame(message))
        self._answers.flush()

    def serve(self, requests: BinaryIO) -> None:
        self.send({"event": "ready", "pid": os.getpid()})
        while (request := read_frame(requests)) is not None:
            self.handle(request)

    def _model(self, name: str, source: dict) -> Any:
        from scout.reconstruct.registry import ModelSource, build_model

        key = (name, json.dumps(source, sort_keys=True))
        if key not in self._models:
            self._models[key] = build_model(name, ModelSource.from_json(source))
        return self._models[key]

    def handle(self, request: dict[str, Any]) -> None:
        from scout.reconstruct.registry import ModelSourceError
        from scout.reconstruct.runner import call_model, load_payload, write_mesh_atomic

        try:
            model = self._model(request["model"], request["source"])
        except ModelSourceError as exc:  # not the model's failure: this process cannot find or trust its source
            self.send({"event": "source_error", "error": str(exc)})
            return
        except BaseException as exc:  # a model that cannot even load is that model's failure
            self.send({"event": "done", "status": "failed", "error": _error_text(exc), "wall_s": 0.0})
            return
        self.send({"event": "loaded", "rss_mb": rss_mb(os.getpid())})
        _reset_self_peak()
        _torch_gpu_peak_mb(reset=True)
        children_before = _children_peak_mb()
        start = time.perf_counter()
        try:
            mesh = call_model(model, load_payload(request["payload"]), int(request.get("seed", 0)))
            wall_s = time.perf_counter() - start
            write_mesh_atomic(mesh, Path(request["out"]))
            status, error = "ok", None
        except BaseException as exc:  # a model's failure of any kind is a result, not this process's end
            status = "timeout" if isinstance(exc, ModelTimeoutError) else "failed"
            wall_s, error = time.perf_counter() - start, _error_text(exc)
        children_after = _children_peak_mb()
        self.send({"event": "done", "status": status, "error": error, "wall_s": wall_s,
                   "self_peak_mb": _self_peak_mb(),
                   "command_peak_mb": children_after if children_after > children_before else None,
                   "torch_gpu_peak_mb": _torch_gpu_peak_mb(reset=False)})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scout.reconstruct.serve",
                                     description="scout's isolated model process (started by the runner)")
    parser.add_argument("--threads", type=int, default=None, help="cap BLAS/OpenMP threads")
    parser.add_argument("--parent", type=int, default=None, help="exit when this process is gone")
    args = parser.parse_args(argv)
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # a model's prints go to stderr, which the parent drains: never into the answers
    signal.signal(signal.SIGTERM, _end_tree)
    if args.parent is not None:
        threading.Thread(target=_watch_parent, args=(args.parent,), daemon=True, name="parent-watchdog").start()
    if args.threads is not None:
        from threadpoolctl import threadpool_limits

        os.environ["OMP_NUM_THREADS"] = str(args.threads)  # for OpenMP libraries a model imports later (open3d)
        threadpool_limits(args.threads)  # for the BLAS and OpenMP already loaded (numpy, scipy)
    ModelServer(answers).serve(sys.stdin.buffer)
    return 0


if __name__ == "__main__":
    sys.exit(main())
