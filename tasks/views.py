"""Load a stored view back into the ViewInput a viewpoint-dependent model reads."""

from __future__ import annotations

import numpy as np

from scout.reconstruct.contract import ViewInput
from tasks.artifacts import read_npy, read_png


def load_view_input(view: dict) -> ViewInput:
    """``view`` is a views-table row (image/depth/mask URIs, K and cam_to_world as flat lists)."""
    rgb = read_png(view["image_uri"])[..., :3]
    depth = read_npy(view["depth_uri"]) if view.get("depth_uri") else None
    mask = read_png(view["mask_uri"]) > 127 if view.get("mask_uri") else None
    if mask is not None and mask.ndim == 3:
        mask = mask[..., 0]
    return ViewInput(rgb=rgb, K=np.asarray(view["K"], float).reshape(3, 3),
                     cam_to_world=np.asarray(view["cam_to_world"], float).reshape(4, 4), depth=depth, mask=mask)
