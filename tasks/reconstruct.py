"""Run a batch of reconstruction cells of one object in one isolated model worker; return rows."""

from __future__ import annotations

import tempfile
from pathlib import Path

from prefect import task

from schemas.rows import ReconstructionRow
from scout.catalog.mesh_io import load_object_mesh
from scout.ids import file_sha256
from scout.reconstruct.runner import IsolatedModelWorker
from tasks.artifacts import ArtifactStore
from tasks.views import load_view_input


def reconstruct_cells_of_object(obj: dict, cells: list[dict], artifacts_root: str, seed: int = 0) -> list[dict]:
    """``cells``: dicts with recon_id, model, model_version, timeout_s and ``view`` (a views row, or None
    for a view-invariant model, which gets the ground-truth mesh through its simulated sensor)."""
    store = ArtifactStore(artifacts_root)
    gt = None
    rows = []
    with tempfile.TemporaryDirectory(prefix="scout-recon-") as tmp, IsolatedModelWorker(threads=1) as worker:
        for cell in cells:
            if cell["view"] is None:
                if gt is None:
                    gt = load_object_mesh(obj["mesh_uri"], obj.get("texture_uri"), obj.get("units") or "m")
                payload = gt
            else:
                payload = load_view_input(cell["view"])
            out = Path(tmp) / f"{cell['recon_id']}.ply"
            result = worker.run(cell["model"], payload, out, cell.get("timeout_s"), seed)
            mesh_uri = sha = None
            if result.status == "ok":
                mesh_uri = store.write_bytes(("recons", obj["dataset"], obj["name"], out.name), out.read_bytes())
                sha = file_sha256(str(out))
            rows.append(ReconstructionRow(
                recon_id=cell["recon_id"], view_id=cell["view"]["view_id"] if cell["view"] else None,
                object_id=obj["object_id"], model=cell["model"], model_version=cell["model_version"],
                status=result.status, error=result.error, mesh_uri=mesh_uri, mesh_sha256=sha,
                wall_s=float(result.wall_s),
                peak_mem_mb=None if result.peak_mem_mb != result.peak_mem_mb else float(result.peak_mem_mb),
            ).to_row())
    return rows


reconstruct_object_cells = task(name="reconstruct-object")(reconstruct_cells_of_object)
