"""Load a stored view back into the ViewInput a viewpoint-dependent model reads."""

from __future__ import annotations

import hashlib

import numpy as np

from scout.reconstruct.contract import ViewInput
from tasks.artifacts import read_bytes, read_npy, read_png


def load_view_input(view: dict) -> ViewInput:
    """``view`` is a views-table row (image/depth/mask URIs, K and cam_to_world as flat lists)."""
    rgb = read_png(view["image_uri"])[..., :3]
    depth = read_npy(view["depth_uri"]) if view.get("depth_uri") else None
    mask = read_png(view["mask_uri"]) > 127 if view.get("mask_uri") else None
    if mask is not None and mask.ndim == 3:
        mask = mask[..., 0]
    return ViewInput(rgb=rgb, K=np.asarray(view["K"], float).reshape(3, 3),
                     cam_to_world=np.asarray(view["cam_to_world"], float).reshape(4, 4), depth=depth, mask=mask)


# the view files behind each model input; K and cam_to_world are the view row's own numbers
INPUT_FILES = {"rgb": "image_uri", "depth": "depth_uri", "mask": "mask_uri"}


def input_digest(view: dict, inputs: list[str] | tuple[str, ...]) -> str | None:
    """sha256 of exactly what a model with these ``inputs`` reads of ``view`` (file bytes, camera numbers), so two
    views it cannot tell apart (the same viewpoint under another lighting, for a model that never reads the RGB)
    have the same digest; None when an input is not one this function knows, or its file is missing (the model
    may then fall back on another input, so nothing is shared)."""
    h = hashlib.sha256()
    for name in sorted(inputs):
        if name in INPUT_FILES:
            uri = view.get(INPUT_FILES[name])
            if not uri:
                return None
            data = read_bytes(uri)
        elif name in ("K", "cam_to_world"):
            data = np.asarray(view[name], dtype=np.float64).tobytes()
        else:
            return None
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()
