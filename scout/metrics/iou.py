"""Volumetric IoU by the generalized winding number (REFERENCE.md §3), robust to open and messy meshes.

Occupancy of 100k points uniform in the fixed cube [-1.05, 1.05]³ (one fixed seed for every pair) is
|w(q)| > 0.5; |w| ignores face orientation. On a closed, consistently oriented surface (every directed edge
has its reverse) w is an integer, exactly the signed number of crossings of any ray from q, and 0 outside
the bounding box: counted there with Embree rays (2-25x faster than the fast winding number on the built-in
models' meshes). Any other mesh uses libigl's fast winding number (Barill et al. 2018).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import igl
import numpy as np
import trimesh

from scout.metrics.contract import Metric, ScoringPair

if TYPE_CHECKING:
    import open3d as o3d


def query_points(n_points: int, half_extent: float, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-half_extent, half_extent, size=(n_points, 3))


# Ray directions for counting crossings, none along an axis or a face plane of axis-aligned geometry; a point's
# occupancy is the majority of three rays, so a ray grazing an edge (float32 Embree) cannot flip it alone.
RAY_DIRECTIONS = np.array([[0.5377, 0.8017, 0.2611], [-0.6905, 0.2195, 0.6893], [0.3172, -0.5430, 0.7775]])
RAY_DIRECTIONS /= np.linalg.norm(RAY_DIRECTIONS, axis=1, keepdims=True)


def _edges_pair_up(faces: np.ndarray) -> bool:
    """Whether every directed edge (a, b) of ``faces`` is matched by a (b, a) as often."""
    a, b = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    n = int(faces.max()) + 1
    return bool(np.array_equal(np.sort(a * n + b), np.sort(b * n + a)))


def is_closed(mesh: trimesh.Trimesh) -> bool:
    """A closed, consistently oriented surface (vertices at identical positions count as one)."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        return False
    if _edges_pair_up(faces):
        return True
    _, merged = np.unique(np.asarray(mesh.vertices), axis=0, return_inverse=True)
    return _edges_pair_up(merged.reshape(-1)[faces])


def crossing_winding_numbers(scene: o3d.t.geometry.RaycastingScene, normals: np.ndarray, points: np.ndarray,
                             direction: np.ndarray) -> np.ndarray:
    """Signed count of the surface crossings of the ray from each point along ``direction`` (the winding
    number at the point when the surface is closed); ``normals``: the scene's face normals (any length)."""
    facing = np.sign(normals @ direction)
    rays = np.empty((len(points), 6), dtype=np.float32)
    rays[:, :3], rays[:, 3:] = points, direction
    import open3d as o3d  # here, not at the top: the metric registry (and every CLI command) imports this module

    hits = scene.list_intersections(o3d.core.Tensor(rays))
    splits = hits["ray_splits"].numpy()
    signs = np.concatenate([facing[hits["primitive_ids"].numpy()], [0.0]])
    return np.where(np.diff(splits) > 0, np.add.reduceat(signs, np.minimum(splits[:-1], len(signs) - 1)), 0.0)


def _closed_occupancy(mesh: trimesh.Trimesh, points: np.ndarray, threshold: float) -> np.ndarray:
    """|w| > threshold for a closed surface: 0 outside its bounding box, a 2-of-3 ray vote inside it."""
    lo, hi = mesh.bounds
    candidates = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
    out = np.zeros(len(points), dtype=bool)
    if candidates.size == 0:  # (open3d crashes on an empty ray list)
        return out
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    corners = vertices[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])

    def inside(which: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return np.abs(crossing_winding_numbers(scene, normals, points[which], direction)) > threshold

    votes = [inside(candidates, d) for d in RAY_DIRECTIONS[:2]]
    split = np.flatnonzero(votes[0] != votes[1])
    if split.size:
        votes[0][split] = inside(candidates[split], RAY_DIRECTIONS[2])
    out[candidates] = votes[0]
    return out


def occupancy(mesh: trimesh.Trimesh, points: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Boolean inside mask of ``points`` for ``mesh``: |generalized winding number| > ``threshold``."""
    if is_closed(mesh) and threshold >= 0:
        return _closed_occupancy(mesh, points, threshold)
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    return np.abs(igl.fast_winding_number(vertices, faces, points)) > threshold


def iou_of_masks(a: np.ndarray, b: np.ndarray) -> float | None:
    """|a ∧ b| / |a ∨ b|, or None when both are empty (undefined)."""
    union = int(np.count_nonzero(a | b))
    return None if union == 0 else int(np.count_nonzero(a & b)) / union


@dataclass(frozen=True)
class VolumetricIoU(Metric):
    """Volumetric IoU in [0, 1], higher is better, worst 0; both volumes empty scores 0 and is flagged."""

    n_points: int = 100_000
    half_extent: float = 1.05
    threshold: float = 0.5
    query_seed: int = 0
    name = "iou"
    direction = "higher"

    @property
    def params(self) -> dict:
        return {"n_points": self.n_points, "domain": f"uniform in [-{self.half_extent}, {self.half_extent}]^3",
                "query_seed": self.query_seed, "inside": f"|winding number| > {self.threshold}",
                "winding": "closed surfaces: signed ray crossings (open3d/Embree, 2 of 3 rays), else "
                            "igl.fast_winding_number (libigl 2.6.3)", "both_empty": 0.0,
                "frame": "unit-sphere (miniball) normalized, registered"}

    @property
    def worst_value(self) -> float:
        return 0.0

    def compute(self, pair: ScoringPair) -> float:
        points = pair.shared(("iou_points", self.n_points, self.half_extent, self.query_seed),
                             lambda: query_points(self.n_points, self.half_extent, self.query_seed), gt_only=True)
        inside = [pair.shared(("occupancy", which, self.n_points, self.half_extent, self.query_seed, self.threshold),
                              lambda m=pair.mesh(which): occupancy(m, points, self.threshold), gt_only=which == "gt")
                  for which in ("recon", "gt")]
        value = iou_of_masks(*inside)
        if value is None:
            pair.flags[self.name] = "both volumes empty: IoU undefined, scored 0"
            return 0.0
        return value
