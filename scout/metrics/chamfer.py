"""Chamfer distances in the PoinTr / MVP convention (REFERENCE.md §2), lower is better.

CD-L1 = ½·(mean_p d(p,G) + mean_g d(g,P)), non-squared; CD-L2 = mean_p d(p,G)² + mean_g d(g,P)², no ½.
Both use the same seeded samples and one nearest-neighbour query per direction (shared through the pair).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from scout.metrics.contract import UNIT_BALL_DIAMETER, Metric, ScoringPair


def chamfer_l1(d_recon_to_gt: np.ndarray, d_gt_to_recon: np.ndarray) -> float:
    return 0.5 * (float(np.mean(d_recon_to_gt)) + float(np.mean(d_gt_to_recon)))


def chamfer_l2(d_recon_to_gt: np.ndarray, d_gt_to_recon: np.ndarray) -> float:
    return float(np.mean(np.square(d_recon_to_gt))) + float(np.mean(np.square(d_gt_to_recon)))


def symmetric_chamfer_l1(a: np.ndarray, b: np.ndarray, tree_b: cKDTree | None = None) -> float:
    """CD-L1 between two point sets (registration's selection criterion); pass ``tree_b`` to reuse it."""
    d_ab, _ = (tree_b or cKDTree(b)).query(a, k=1)
    d_ba, _ = cKDTree(a).query(b, k=1)
    return chamfer_l1(d_ab, d_ba)


def _params(n_points: int, convention: str) -> dict:
    return {"n_points": n_points, "convention": convention, "sampling": "trimesh area-weighted, seeded",
            "frame": "unit-sphere (miniball) normalized, registered"}


@dataclass(frozen=True)
class ChamferL1(Metric):
    """CD-L1 on ``n_points`` samples per surface; worst value 2 = two points at opposite ends of the unit sphere."""

    n_points: int = 10_000
    name = "cd_l1"
    direction = "lower"

    @property
    def params(self) -> dict:
        return _params(self.n_points, "0.5*(mean d + mean d), Euclidean, non-squared (PoinTr L1)")

    @property
    def worst_value(self) -> float:
        return UNIT_BALL_DIAMETER

    def compute(self, pair: ScoringPair) -> float:
        return chamfer_l1(pair.nearest("recon", self.n_points)[0], pair.nearest("gt", self.n_points)[0])


@dataclass(frozen=True)
class ChamferL2(Metric):
    """CD-L2 on ``n_points`` samples per surface; worst value 8 = 2² + 2² (opposite ends of the unit sphere)."""

    n_points: int = 10_000
    name = "cd_l2"
    direction = "lower"

    @property
    def params(self) -> dict:
        return _params(self.n_points, "mean d^2 + mean d^2, squared Euclidean, no 1/2 (PoinTr L2)")

    @property
    def worst_value(self) -> float:
        return 2.0 * UNIT_BALL_DIAMETER ** 2

    def compute(self, pair: ScoringPair) -> float:
        return chamfer_l2(pair.nearest("recon", self.n_points)[0], pair.nearest("gt", self.n_points)[0])
