"""Lift depth pixels back to world points: the inverse of what the renderer draws."""

from __future__ import annotations

import numpy as np

from scout.errors import InvalidInputError


def backproject(depth: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray,
                mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) world points of the pixels with depth > 0 (and ``mask``), in row-major pixel order.

    ``depth`` is z-depth along the optical axis; pixel (row, col) is the ray through (col + 0.5, row + 0.5)
    in ``K``'s coordinates; ``cam_to_world`` uses OpenCV axes (see scout.render.camera).
    """
    depth = np.asarray(depth)
    K, cam_to_world = np.asarray(K, float), np.asarray(cam_to_world, float)
    if depth.ndim != 2 or K.shape != (3, 3) or cam_to_world.shape != (4, 4):
        raise InvalidInputError(f"backproject needs an (H, W) depth, 3x3 K and 4x4 cam_to_world; got "
                                f"{depth.shape}, {K.shape}, {cam_to_world.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        mask = np.asarray(mask, bool)
        if mask.shape != depth.shape:
            raise InvalidInputError(f"mask shape {mask.shape} does not match depth shape {depth.shape}")
        valid &= mask
    rows, cols = np.nonzero(valid)
    z = depth[rows, cols].astype(float)
    pixels = np.stack([cols + 0.5, rows + 0.5, np.ones_like(z)], axis=1)
    camera_points = (pixels @ np.linalg.inv(K).T) * z[:, None]
    return camera_points @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
