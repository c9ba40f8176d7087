"""Unit-sphere normalization with the minimum enclosing ball (``miniball``, as the SCOUT paper does)."""

from __future__ import annotations

import miniball
import numpy as np
import trimesh

from scout.errors import InvalidInputError

def _ball_in_span(points: np.ndarray, seed: int) -> tuple[np.ndarray, float]:
    """(centre, squared radius) of a small set's miniball, solved in the set's affine span.

    miniball's circumsphere solve is singular for affinely dependent support sets (coplanar or colinear
    points: a core set taken from a surface of revolution is often coplanar). The minimal ball of a set
    has its centre in the set's span, so solving there is exact.
    """
    mean = points.mean(axis=0)
    _, singular, basis = np.linalg.svd(points - mean, full_matrices=False)
    rank = int(np.count_nonzero(singular > 1e-12 * max(singular[0], 1e-300)))
    if rank == 0:
        return points[0].copy(), 0.0
    center, r2 = miniball.get_bounding_ball((points - mean) @ basis[:rank].T, rng=np.random.default_rng(seed))
    return mean + np.asarray(center, float) @ basis[:rank], float(r2)


def _core_set_ball(points: np.ndarray, seed: int, max_rounds: int = 100) -> tuple[np.ndarray, float]:
    """Exact miniball of ``points`` computed on a small core set that grows by the worst violators.

    Exact shortcut: a ball that is minimal for a subset and encloses every point is the (unique)
    minimal ball of the whole set. miniball's pure-Python Welzl takes 8 s on an 8k-vertex scan; started
    from the two x-extremes and grown by the farthest violator, the core stays near 10 points (~50 ms).
    """
    core = np.unique([points[:, 0].argmin(), points[:, 0].argmax()])
    for _ in range(max_rounds):
        center, r2 = _ball_in_span(points[core], seed)
        d2 = np.sum(np.square(points - center), axis=1)
        outside = np.flatnonzero(d2 > r2 * (1.0 + 1e-10) + 1e-300)
        if outside.size == 0:
            return center, float(np.sqrt(r2))
        core = np.union1d(core, [outside[np.argmax(d2[outside])]])
    raise InvalidInputError(f"miniball did not converge on {len(points)} points in {max_rounds} rounds")


def bounding_ball(points: np.ndarray, seed: int = 0) -> tuple[np.ndarray, float]:
    """Centre and radius of the minimum enclosing ball of 3D ``points`` (exact, also for flat sets)."""
    points = np.asarray(points, dtype=np.float64)  # duplicates are harmless: a core set holds indices
    if len(points) == 0 or not np.all(np.isfinite(points)):
        raise InvalidInputError(f"cannot bound {len(points)} points (empty or non-finite)")
    return _core_set_ball(points, seed)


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
