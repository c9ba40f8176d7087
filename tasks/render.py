"""Render every missing view of one object: load the mesh and build the scene once, then write files."""

from __future__ import annotations

import gc
import hashlib

from scout.catalog.mesh_io import load_object_mesh
from scout.render.camera import ViewSpec
from schemas.rows import ViewRow
from tasks.artifacts import ArtifactStore
from tasks.memory import worker_task


def view_files(store: ArtifactStore, obj: dict, view_id: str) -> dict[str, tuple[str, ...]]:
    base = ("views", obj["dataset"], obj["name"])
    return {kind: base + (f"{view_id}_{kind}.{ext}",)
            for kind, ext in (("rgb", "png"), ("depth", "npy"), ("mask", "png"), ("camera", "json"))}


def render_views_of_object(obj: dict, cells: list[dict], artifacts_root: str, width: int, height: int,
                           fov_y_deg: float) -> list[dict]:
    """Render ``cells`` (view_id, protocol, elevation, azimuth, lighting) of ``obj``; return view rows."""
    from scout.render.backend import ObjectRenderer  # imported here so planning never loads OpenGL

    store = ArtifactStore(artifacts_root)
    mesh = load_object_mesh(obj["mesh_uri"], obj.get("texture_uri"), obj.get("units") or "m")
    rows = []
    with ObjectRenderer(mesh, width=width, height=height, fov_y_deg=fov_y_deg) as renderer:
        for cell in cells:
            view = renderer.render_view(ViewSpec(cell["protocol"], cell["elevation"], cell["azimuth"],
                                                 cell["lighting"]))
            files = view_files(store, obj, cell["view_id"])
            rgb_uri = store.write_png(files["rgb"], view.rgb)
            depth_uri = store.write_npy(files["depth"], view.depth.astype("float32"))
            mask_uri = store.write_png(files["mask"], (view.mask.astype("uint8") * 255))
            camera_uri = store.write_json(files["camera"], view.camera.to_json())
            rows.append(ViewRow(
                view_id=cell["view_id"], object_id=obj["object_id"], protocol=cell["protocol"],
                elevation=cell["elevation"], azimuth=cell["azimuth"], distance=float(view.distance),
                lighting=cell["lighting"], width=width, height=height,
                K=view.camera.K.ravel().tolist(), cam_to_world=view.camera.cam_to_world.ravel().tolist(),
                image_uri=rgb_uri, depth_uri=depth_uri, mask_uri=mask_uri, camera_uri=camera_uri,
                image_sha256=hashlib.sha256(view.rgb.tobytes()).hexdigest(), renderer=cell["renderer"],
            ).to_row())
    gc.collect()  # trimesh meshes and their visuals reference each other; free them per object (flat RSS)
    return rows


render_object_views = worker_task("render-object-views")(render_views_of_object)
