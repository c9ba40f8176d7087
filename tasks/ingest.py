"""The real captures of one BigBIRD object: which there are (for planning) and their ingestion as views
(lighting ``real``, true camera poses)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
from PIL import Image

from schemas.rows import ViewRow
from scout.catalog.bigbird import bigbird_views
from scout.catalog.record import ObjectRecord
from scout.ids import view_id
from tasks.artifacts import ArtifactStore
from tasks.memory import worker_task
from tasks.render import view_files

REAL_PROTOCOL = "bigbird"


def real_view_config(camera: str, angle: int) -> str:
    """The capture's identity within its object (stands in for the renderer config in view_id)."""
    return f"real/{camera}_{angle}"


def object_record(obj: dict) -> ObjectRecord:
    meta = obj.get("source_meta")
    return ObjectRecord(dataset=obj["dataset"], name=obj["name"], category=obj.get("category") or "Unknown",
                        mesh_uri=obj["mesh_uri"], mesh_sha256=obj.get("mesh_sha256") or "",
                        units=obj.get("units") or "m", texture_uri=obj.get("texture_uri"),
                        source_meta=json.loads(meta) if isinstance(meta, str) else (meta or {}))


def capture_cells(obj: dict, root: str) -> list[dict]:
    """{view_id, config} of every capture of ``obj`` under the dataset ``root`` (reads its calibration)."""
    cells = []
    for capture in bigbird_views(Path(root), object_record(obj)):
        config = real_view_config(capture.camera, capture.angle)
        cells.append({"view_id": view_id(obj["object_id"], REAL_PROTOCOL, capture.elevation, capture.azimuth, "real",
                                         config), "config": config})
    return cells


def ingest_views_of_object(obj: dict, root: str, view_ids: dict[str, str], artifacts_root: str) -> list[dict]:
    """Rows for the captures whose ``real_view_config`` is a key of ``view_ids`` (the missing ones).

    The depth maps are in the IR camera's frame, not registered to the RGB image, so no depth is attached
    (models that need depth record a failure on these views rather than read misaligned depth).
    """
    store = ArtifactStore(artifacts_root)
    rows = []
    for real in bigbird_views(Path(root), object_record(obj)):
        config = real_view_config(real.camera, real.angle)
        if config not in view_ids:
            continue
        vid = view_ids[config]
        files = view_files(store, obj, vid)
        rgb = np.asarray(Image.open(real.rgb_path).convert("RGB"))
        mask = real.mask
        camera = {"K": real.K.tolist(), "cam_to_world": real.cam_to_world.tolist(), "width": real.width,
                  "height": real.height, "near": 0.05, "far": 5.0, "source": str(real.rgb_path)}
        rows.append(ViewRow(
            view_id=vid, object_id=obj["object_id"], protocol=REAL_PROTOCOL, elevation=real.elevation,
            azimuth=real.azimuth, distance=float(np.linalg.norm(real.cam_to_world[:3, 3])), lighting="real",
            width=real.width, height=real.height, K=real.K.ravel().tolist(),
            cam_to_world=real.cam_to_world.ravel().tolist(), image_uri=store.write_png(files["rgb"], rgb),
            depth_uri=None, mask_uri=None if mask is None else store.write_png(files["mask"], mask.astype(np.uint8) * 255),
            camera_uri=store.write_json(files["camera"], camera),
            image_sha256=hashlib.sha256(rgb.tobytes()).hexdigest(), renderer=config).to_row())
    return rows


ingest_object_views = worker_task("ingest-real-views")(ingest_views_of_object)
