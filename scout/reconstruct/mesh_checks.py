"""Checks every model output passes before it is stored, so broken meshes become failed rows, not scores."""

from __future__ import annotations

import numpy as np
import trimesh

from scout.errors import ScoutError

MIN_FACES = 4
MAX_FACES = 5_000_000  # scoring samples surfaces: more faces only cost memory and time (a 10^7-face mesh ~1 GB)
MAX_EXTENT_M = 100.0  # a tabletop object larger than 100 m is a unit or transform bug
MIN_AREA_M2 = 1e-10


class InvalidMeshError(ScoutError):
    """A model returned a mesh that cannot be scored (empty, non-finite, degenerate or absurdly large)."""


def check_face_count(faces: int) -> None:
    """Refuse a mesh with more than MAX_FACES faces (before loading it, where the count is known up front)."""
    if faces > MAX_FACES:
        raise InvalidMeshError(f"model returned a mesh with {faces:,} faces (> {MAX_FACES:,}); simplify it "
                               f"(e.g. lower the marching-cubes resolution) before returning it")


def check_output_mesh(mesh: object) -> trimesh.Trimesh:
    """Return ``mesh`` if it is a usable triangle mesh, else raise InvalidMeshError saying why."""
    if not isinstance(mesh, trimesh.Trimesh):
        raise InvalidMeshError(f"model returned {type(mesh).__name__}, expected trimesh.Trimesh")
    if len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise InvalidMeshError(f"model returned an empty mesh ({len(mesh.vertices)} vertices, "
                               f"{len(mesh.faces)} faces)")
    vertices = np.asarray(mesh.vertices)
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(vertices), axis=1)))
        raise InvalidMeshError(f"model returned a mesh with {bad} non-finite vertices (NaN/inf)")
    check_face_count(len(mesh.faces))
    if len(mesh.faces) < MIN_FACES:
        raise InvalidMeshError(f"model returned a degenerate mesh with {len(mesh.faces)} faces "
                               f"(< {MIN_FACES})")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InvalidMeshError(f"model returned faces indexing vertices outside 0..{len(vertices) - 1}")
    area = float(mesh.area)
    if not np.isfinite(area) or area < MIN_AREA_M2:
        raise InvalidMeshError(f"model returned a degenerate mesh of area {area:.3g} m^2")
    extent = float(np.max(mesh.extents))
    if extent > MAX_EXTENT_M:
        raise InvalidMeshError(f"model returned a mesh {extent:.3g} m across (> {MAX_EXTENT_M} m); "
                               f"check its units and transform")
    return mesh
