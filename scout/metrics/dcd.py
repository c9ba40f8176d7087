"""Density-aware Chamfer Distance (Wu et al. 2021) exactly as ``calc_dcd`` computes it (REFERENCE.md §1).

The official code exponentiates **squared** distances (chamfer_3DDist returns squared distances), uses
α = 1000, λ = 1, non_reg = False, and 2048 vs 2048 points at evaluation; so does this module. On CPU the
two nearest-neighbour queries come from cKDTree and the n_x̂ / n_ŷ counts from np.bincount.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scout.metrics.contract import Metric, ScoringPair


def dcd_from_nearest(dist1: np.ndarray, idx1: np.ndarray, dist2: np.ndarray, idx2: np.ndarray,
                     alpha: float = 1000.0, n_lambda: float = 1.0) -> float:
    """DCD from squared nearest distances: ``dist1/idx1`` gt→prediction, ``dist2/idx2`` prediction→gt."""
    n_gt, n_x = len(dist1), len(dist2)
    frac_21, frac_12 = n_gt / n_x, n_x / n_gt
    count1 = np.bincount(idx1, minlength=n_x)[idx1].astype(np.float64) ** n_lambda  # n_x̂(g)
    count2 = np.bincount(idx2, minlength=n_gt)[idx2].astype(np.float64) ** n_lambda  # n_ŷ(p)
    loss1 = np.mean(1.0 - np.exp(-alpha * dist1) * frac_21 / (count1 + 1e-6))
    loss2 = np.mean(1.0 - np.exp(-alpha * dist2) * frac_12 / (count2 + 1e-6))
    return float((loss1 + loss2) / 2.0)


@dataclass(frozen=True)
class DensityAwareChamfer(Metric):
    """DCD in [0, 1] (lower is better, worst 1); note the α=1000 length scale (1/√α ≈ 0.032) is below the
    spacing of 2048 points on a radius-1 surface, so independent samples of one surface already score high."""

    n_points: int = 2048
    alpha: float = 1000.0
    n_lambda: float = 1.0
    name = "dcd"
    direction = "lower"

    @property
    def params(self) -> dict:
        return {"n_points": self.n_points, "alpha": self.alpha, "n_lambda": self.n_lambda, "non_reg": False,
                "distance": "squared Euclidean (official calc_dcd)",
                "source": "wutong16/Density_aware_Chamfer_Distance utils_v2/model_utils.py::calc_dcd",
                "frame": "unit-sphere (miniball) normalized, registered"}

    @property
    def worst_value(self) -> float:
        return 1.0

    def compute(self, pair: ScoringPair) -> float:
        d_gt, i_gt = pair.nearest("gt", self.n_points)
        d_x, i_x = pair.nearest("recon", self.n_points)
        return dcd_from_nearest(np.square(d_gt), i_gt, np.square(d_x), i_x, self.alpha, self.n_lambda)
