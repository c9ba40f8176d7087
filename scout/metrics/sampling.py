"""Seeded, area-weighted surface sampling shared by registration and every point-based metric."""

from __future__ import annotations

import hashlib

import numpy as np
import trimesh

from scout.errors import InvalidInputError


def mesh_fingerprint(mesh: trimesh.Trimesh) -> list[int]:
    """128-bit digest of the vertex and face arrays as four 32-bit words (seed material)."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return [int.from_bytes(digest.digest()[i:i + 4], "little") for i in range(0, 16, 4)]


def sample_seed(mesh: trimesh.Trimesh, seed: int, n: int) -> np.random.SeedSequence:
    """Random stream of an ``n``-point sample of ``mesh``: a function of (mesh content, seed, n) only.

    Two byte-identical meshes therefore get identical samples (and score exactly perfect), while any
    two different meshes, even ones sharing a face order, are sampled independently, so a score does
    not depend on how a reconstruction orders or subdivides its faces.
    """
    return np.random.SeedSequence([int(seed), int(n), *mesh_fingerprint(mesh)])


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    """``n`` points uniform by area on ``mesh`` (trimesh's sampler), the same for the same (mesh, n, seed)."""
    if n <= 0:
        raise InvalidInputError(f"sample count must be positive, got {n}")
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise InvalidInputError(f"cannot sample a surface with {len(mesh.faces)} faces and area {mesh.area:.3g}")
    points, _ = trimesh.sample.sample_surface(mesh, n, seed=np.random.default_rng(sample_seed(mesh, seed, n)))
    return np.ascontiguousarray(points, dtype=np.float64)
