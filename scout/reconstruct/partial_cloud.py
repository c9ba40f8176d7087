"""View geometry the viewpoint-dependent models share: pixel rays, back-projection of the masked depth
into a world-frame partial cloud, projection back into the view, and free-space tests against it.
"""

from __future__ import annotations

import numpy as np

from scout.errors import InvalidInputError
from scout.reconstruct.contract import ViewInput
from scout.render.backproject import backproject as backproject_depth

# visibility labels of world points tested against one depth view
OUTSIDE, FREE, SURFACE, OCCLUDED = 0, 1, 2, 3


def object_mask(view: ViewInput) -> np.ndarray:
    """Boolean object mask: the given mask, else the pixels with depth."""
    if view.mask is not None:
        return view.mask
    if view.depth is not None:
        return view.depth > 0
    raise InvalidInputError("the view has neither a mask nor a depth map; the model cannot find the object")


def camera_center(view: ViewInput) -> np.ndarray:
    return view.cam_to_world[:3, 3].copy()


def pixel_rays(view: ViewInput, us: np.ndarray, vs: np.ndarray) -> np.ndarray:
    """Unit world-space directions of the rays through pixel centres (us, vs) (column, row indices)."""
    pixels = np.stack([np.asarray(us, float) + 0.5, np.asarray(vs, float) + 0.5, np.ones(len(us))], axis=1)
    directions = pixels @ np.linalg.inv(view.K).T @ view.cam_to_world[:3, :3].T
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def backproject(view: ViewInput, max_points: int | None = None, seed: int = 0) -> np.ndarray:
    """World points (N, 3) of the masked depth pixels, optionally a seeded random subset of ``max_points``."""
    view.require("backproject", "depth")
    points = backproject_depth(view.depth, view.K, view.cam_to_world, object_mask(view))
    if len(points) == 0:
        raise InvalidInputError("the view's mask and depth share no pixel; there is no object to reconstruct")
    if max_points is not None and len(points) > max_points:
        points = points[np.sort(np.random.default_rng(seed).choice(len(points), max_points, replace=False))]
    return points


def project(view: ViewInput, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates (N, 2) and camera z-depths (N,) of world points."""
    world_to_cam = np.linalg.inv(view.cam_to_world)
    camera_points = points @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    z = camera_points[:, 2]
    safe_z = np.where(np.abs(z) < 1e-9, 1e-9, z)
    uv = (camera_points[:, :2] / safe_z[:, None]) * np.diag(view.K)[:2] + view.K[:2, 2]
    return uv, z


def visibility_labels(view: ViewInput, points: np.ndarray, tolerance: float) -> np.ndarray:
    """Label world points against the view: OUTSIDE the image, in observed FREE space, on the observed
    SURFACE (within ``tolerance`` metres of the depth) or OCCLUDED behind it."""
    view.require("visibility_labels", "depth")
    uv, z = project(view, points)
    cols, rows = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    inside = (z > 0) & (cols >= 0) & (cols < view.width) & (rows >= 0) & (rows < view.height)
    labels = np.full(len(points), OUTSIDE, dtype=np.int8)
    observed = np.where(object_mask(view), view.depth, 0.0)[rows[inside], cols[inside]]
    z_in = z[inside]
    inside_labels = np.where(observed <= 0, FREE, OCCLUDED).astype(np.int8)  # background: nothing there
    on_object = observed > 0
    inside_labels[on_object & (z_in < observed - tolerance)] = FREE
    inside_labels[on_object & (np.abs(z_in - observed) <= tolerance)] = SURFACE
    labels[inside] = inside_labels
    return labels


def horizontal_view_direction(view: ViewInput) -> np.ndarray:
    """Unit xy direction the camera looks along (image-up's opposite for a camera looking straight down)."""
    forward = view.cam_to_world[:3, 2]
    horizontal = np.array([forward[0], forward[1], 0.0])
    if np.linalg.norm(horizontal) < 1e-3:
        down = view.cam_to_world[:3, 1]
        horizontal = np.array([-down[0], -down[1], 0.0])
    return horizontal / np.linalg.norm(horizontal)
