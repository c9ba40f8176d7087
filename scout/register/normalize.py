"""Unit-sphere normalization with the minimum enclosing ball (``miniball``, as the SCOUT paper does)."""

from __future__ import annotations

import miniball
import numpy as np
import trimesh

from scout.errors import InvalidInputError

def _core_set_ball(points: np.ndarray, seed: int, max_rounds: int = 100) -> tuple[np.ndarray, float]:
    """Exact miniball of ``points`` computed on a small core set that grows by the worst violators.

    Exact shortcut: a ball that is minimal for a subset and encloses every point is the (unique)
    minimal ball of the whole set. miniball's pure-Python Welzl takes 8 s on an 8k-vertex scan; started
    from the two x-extremes and grown by the farthest violator, the core stays near 10 points (~50 ms).
    """
    core = np.unique([points[:, 0].argmin(), points[:, 0].argmax()])
    for _ in range(max_rounds):
        center, r2 = miniball.get_bounding_ball(points[core], rng=np.random.default_rng(seed))
        d2 = np.sum(np.square(points - center), axis=1)
        outside = np.flatnonzero(d2 > r2 * (1.0 + 1e-10) + 1e-300)
        if outside.size == 0:
            return np.asarray(center, float), float(np.sqrt(r2))
        core = np.union1d(core, [outside[np.argmax(d2[outside])]])
    raise InvalidInputError(f"miniball did not converge on {len(points)} points in {max_rounds} rounds")


def bounding_ball(points: np.ndarray, seed: int = 0) -> tuple[np.ndarray, float]:
    """Centre and radius of the minimum enclosing ball of 3D ``points`` (exact; flat sets solved in their span)."""
    points = np.asarray(points, dtype=np.float64)  # duplicates are harmless: a core set holds indices
    if len(points) == 0 or not np.all(np.isfinite(points)):
        raise InvalidInputError(f"cannot bound {len(points)} points (empty or non-finite)")
    mean = points.mean(axis=0)
    _, singular, basis = np.linalg.svd(points - mean, full_matrices=False)
    rank = int(np.count_nonzero(singular > 1e-12 * max(singular[0], 1e-300)))
    if rank == 0:
        return points[0].copy(), 0.0
    if rank == 3:
        return _core_set_ball(points, seed)
    # miniball's circumsphere solve is singular for coplanar/colinear support sets: solve in the span.
    center, radius = _core_set_ball((points - mean) @ basis[:rank].T, seed)
    return mean + center @ basis[:rank], radius


def normalize_unit_sphere(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, np.ndarray, float]:
    """Copy of ``mesh`` moved and scaled so its minimum enclosing ball is the unit sphere at the origin.

    Only vertices referenced by faces count (stray vertices must not set the scale). Returns the
    normalized mesh, the original ball centre and the original radius.
    """
    if len(mesh.faces) == 0:
        raise InvalidInputError("cannot normalize a mesh without faces")
    center, radius = bounding_ball(np.asarray(mesh.vertices)[np.unique(mesh.faces)])
    if not radius > 0:
        raise InvalidInputError(f"cannot normalize a mesh whose vertices all coincide at {center.tolist()}")
    normalized = mesh.copy()
    normalized.apply_transform(similarity(1.0 / radius, -center / radius))
    return normalized, center, radius


def similarity(scale: float, translation: np.ndarray) -> np.ndarray:
    """4x4 of x -> scale·x + translation."""
    transform = np.diag([scale, scale, scale, 1.0])
    transform[:3, 3] = translation
    return transform
