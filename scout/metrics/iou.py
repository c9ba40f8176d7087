"""Volumetric IoU by the generalized winding number (REFERENCE.md §3), robust to open and messy meshes.

Occupancy of 100k points uniform in the fixed cube [-1.05, 1.05]³ (one fixed seed for every pair) is
|w(q)| > 0.5 with libigl's fast winding number (Barill et al. 2018); |w| ignores face orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np
import trimesh

from scout.metrics.contract import Metric, ScoringPair


def query_points(n_points: int, half_extent: float, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-half_extent, half_extent, size=(n_points, 3))


def occupancy(mesh: trimesh.Trimesh, points: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Boolean inside mask of ``points`` for ``mesh``: |generalized winding number| > ``threshold``."""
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
                "winding": "igl.fast_winding_number (libigl 2.6.3)", "both_empty": 0.0,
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
