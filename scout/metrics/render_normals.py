"""CPU ray-cast normal and silhouette images of a mesh (open3d RaycastingScene; no GL needed)."""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from scout.render.camera import Camera, orbit_camera

if TYPE_CHECKING:
    import open3d as o3d


def raycasting_scene(mesh: trimesh.Trimesh) -> o3d.t.geometry.RaycastingScene:
    import open3d as o3d  # here, not at the top: the metric registry (and every CLI command) imports this module

    tmesh = o3d.t.geometry.TriangleMesh(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.int32)))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(tmesh)
    return scene


def normalized_frame_camera(elevation: float, azimuth: float, resolution: int, fov_y_deg: float) -> Camera:
    """Orbit camera around the origin framing the unit sphere (the normalized frame), z up."""
    return orbit_camera(np.zeros(3), 1.0, elevation, azimuth, resolution, resolution, fov_y_deg=fov_y_deg)


@lru_cache(maxsize=8)
def _camera_frame_directions(width: int, height: int, k_bytes: bytes) -> np.ndarray:
    """Unit ray directions through pixel centres in the camera frame (same for every view of a protocol)."""
    K = np.frombuffer(k_bytes).reshape(3, 3)
    v, u = np.mgrid[0:height, 0:width]
    pixels = np.stack([u.ravel() + 0.5, v.ravel() + 0.5, np.ones(u.size)], axis=1)
    directions = pixels @ np.linalg.inv(K).T
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    directions.setflags(write=False)
    return directions


def camera_rays(camera: Camera) -> np.ndarray:
    """(H·W, 6) float32 rays (origin, unit direction) through pixel centres, OpenCV camera convention."""
    local = _camera_frame_directions(camera.width, camera.height, np.ascontiguousarray(camera.K, float).tobytes())
    rays = np.empty((len(local), 6), dtype=np.float32)
    rays[:, :3] = camera.cam_to_world[:3, 3]
    rays[:, 3:] = local @ camera.cam_to_world[:3, :3].T
    return rays


def render_normals(scene: o3d.t.geometry.RaycastingScene, rays: np.ndarray,
                   shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Silhouette mask and unit face normals (``shape`` + (3,)) along ``rays``, turned to face the camera.

    Turning normals toward the viewer makes the image independent of face winding, which generated
    meshes often get wrong; it is what a rendered visible-surface normal map shows.
    """
    import open3d as o3d

    hits = scene.cast_rays(o3d.core.Tensor(rays))
    mask = np.isfinite(hits["t_hit"].numpy())
    normals = hits["primitive_normals"].numpy().astype(np.float64)
    facing = np.einsum("ij,ij->i", normals, rays[:, 3:]) > 0
    normals[facing] *= -1.0
    normals[~mask] = 0.0
    return mask.reshape(shape), normals.reshape(shape + (3,))
