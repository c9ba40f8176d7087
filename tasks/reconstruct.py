"""Run a batch of reconstruction cells of one object in this worker's long-lived model process; return rows.

Within a batch, a model runs once per distinct input: a view it cannot tell apart from one it already ran on
(the same viewpoint under the other lighting, for the geometry-only models) gets a copy of that run's mesh and
row (status, error, measured costs). The built-in models are deterministic given their inputs and seed."""

from __future__ import annotations

import atexit
import hashlib
import os
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from schemas.rows import ReconstructionRow
from scout.reconstruct.registry import ModelSource
from scout.reconstruct.runner import IsolatedModelWorker, ObjectMesh
from tasks.artifacts import ArtifactStore
from tasks.memory import worker_task
from tasks.views import input_digest, load_view_input

MEMORY_LIMIT_ENV = "SCOUT_MODEL_MEMORY_LIMIT_MB"

_idle: list[IsolatedModelWorker] = []  # model processes of this worker process, kept between batches
_lock = threading.Lock()


def _memory_limit_mb() -> float | None:
    """The model process tree's memory cap: ``$SCOUT_MODEL_MEMORY_LIMIT_MB``, else the Dask worker's memory
    limit (the model runs outside the worker process, so Dask itself would not see it), else none."""
    if os.environ.get(MEMORY_LIMIT_ENV):
        return float(os.environ[MEMORY_LIMIT_ENV])
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
    return limit / 2**20 if limit else None


@contextmanager
def model_worker() -> Iterator[IsolatedModelWorker]:
    """A model process of this worker process: one kept from an earlier batch, or a new one (one per thread at
    most), so batches pay no start-up after the first."""
    with _lock:
        worker = _idle.pop() if _idle else IsolatedModelWorker(threads=1)
    worker.memory_limit_mb = _memory_limit_mb()
    try:
        yield worker
    finally:
        with _lock:
            _idle.append(worker)


@atexit.register
def close_model_processes() -> int:
    """End this worker process's idle model processes (those between batches): the reconstruct flow calls it on
    every worker when its stage ends, so a later stage does not share the worker's memory with them. Returns how
    many were closed; a batch still running keeps its own."""
    closed = 0
    with _lock:
        while _idle:
            _idle.pop().close()
            closed += 1
    return closed


def reconstruct_cells_of_object(obj: dict, cells: list[dict], artifacts_root: str, seed: int = 0) -> list[dict]:
    """``cells``: dicts with recon_id, model, model_version, timeout_s, ``inputs`` (what the model reads), ``source``
    (ModelSource JSON) and ``view`` (a views row, or None for a view-invariant model, which gets the ground-truth
    mesh through its sensor)."""
    store = ArtifactStore(artifacts_root)
    gt = ObjectMesh(obj["mesh_uri"], obj.get("texture_uri"), obj.get("units") or "m")
    rows = []
    runs: dict[tuple, tuple] = {}  # (model, version, input digest) -> (result, its mesh file or None)
    with tempfile.TemporaryDirectory(prefix="scout-recon-") as tmp, model_worker() as worker:
        for cell in cells:
            view = cell["view"]
            digest = input_digest(view, cell["inputs"]) if view is not None and cell.get("inputs") else None
            key = (cell["model"], cell["model_version"], digest)
            if digest is None or key not in runs:
                out = Path(tmp) / f"{cell['recon_id']}.ply"
                result = worker.run(cell["model"], gt if view is None else load_view_input(view), out,
                                    cell["timeout_s"], seed, source=ModelSource.from_json(cell["source"]))
                runs[key] = (result, out if result.status == "ok" else None)
            result, mesh_file = runs[key]
            mesh_uri = sha = None
            if mesh_file is not None:
                mesh = mesh_file.read_bytes()
                mesh_uri = store.write_bytes(("recons", obj["dataset"], obj["name"], f"{cell['recon_id']}.ply"), mesh)
                sha = hashlib.sha256(mesh).hexdigest()
            rows.append(ReconstructionRow(
                recon_id=cell["recon_id"], view_id=view["view_id"] if view else None,
                object_id=obj["object_id"], model=cell["model"], model_version=cell["model_version"],
                status=result.status, error=result.error, mesh_uri=mesh_uri, mesh_sha256=sha,
                wall_s=float(result.wall_s), peak_mem_mb=result.peak_mem_mb, peak_gpu_mem_mb=result.peak_gpu_mem_mb,
            ).to_row())
    return rows


reconstruct_object_cells = worker_task("reconstruct-object")(reconstruct_cells_of_object)
