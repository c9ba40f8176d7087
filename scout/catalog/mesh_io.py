"""Load any object mesh into scout's canonical world frame: metres, z-up, xy-centred, resting on z = 0.

Every stage (rendering, scanners, scoring) loads ground truth through here, so they agree on the frame.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import trimesh
from PIL import Image

from scout.errors import InvalidInputError, MissingResourceError

UNIT_TO_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}


def uri_to_path(uri: str) -> Path:
    """Local path of a ``file://`` URI (or a plain path)."""
    parsed = urlparse(uri)
    if parsed.scheme in ("", "file"):
        return Path(unquote(parsed.path) if parsed.scheme else uri)
    raise InvalidInputError(f"{uri!r} is not a local file URI; only file:// meshes load directly")


def path_to_uri(path: str | Path) -> str:
    return Path(path).resolve().as_uri()


def canonical_transform(mesh: trimesh.Trimesh) -> np.ndarray:
    """4x4 that moves ``mesh`` so its xy bounding-box centre is at the origin and its lowest point at z = 0."""
    lo, hi = mesh.bounds
    transform = np.eye(4)
    transform[:3, 3] = [-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]]
    return transform


def read_mesh_file(path: Path, texture_path: Path | None = None) -> trimesh.Trimesh:
    """Read one mesh file as a single Trimesh (scenes are concatenated), attaching a texture if given."""
    if not path.is_file():
        raise MissingResourceError(f"mesh file {path} does not exist")
    try:
        loaded = trimesh.load(str(path), process=False, force=None)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InvalidInputError(f"cannot read mesh {path}: {exc}") from exc
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)] if loaded.geometry else []
        if not geoms:
            raise InvalidInputError(f"mesh {path} holds no triangle geometry")
        mesh = geoms[0] if len(geoms) == 1 else trimesh.util.concatenate(geoms)
    elif isinstance(loaded, trimesh.Trimesh):
        mesh = loaded
    else:
        raise InvalidInputError(f"mesh {path} holds no triangle geometry (got {type(loaded).__name__})")
    if texture_path is not None:
        if not texture_path.is_file():
            raise MissingResourceError(f"texture {texture_path} of mesh {path} does not exist")
        uv = getattr(mesh.visual, "uv", None)
        if uv is None:
            raise InvalidInputError(f"mesh {path} has no UV coordinates for texture {texture_path}")
        image = Image.open(texture_path).convert("RGB")
        # white diffuse: trimesh's default material (0.4 grey) would darken the texture when rendered
        material = trimesh.visual.material.SimpleMaterial(image=image, diffuse=[255, 255, 255, 255])
        mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return mesh


def load_object_mesh(mesh_uri: str, texture_uri: str | None = None, units: str = "m") -> trimesh.Trimesh:
    """The object's mesh in the canonical world frame (metres, xy-centred, resting on z = 0)."""
    if units not in UNIT_TO_METRES:
        raise InvalidInputError(f"unknown units {units!r}; expected one of {sorted(UNIT_TO_METRES)}")
    texture = uri_to_path(texture_uri) if texture_uri else None
    mesh = read_mesh_file(uri_to_path(mesh_uri), texture)
    scale = UNIT_TO_METRES[units]
    if scale != 1.0:
        mesh.apply_scale(scale)
    mesh.apply_transform(canonical_transform(mesh))
    return mesh
