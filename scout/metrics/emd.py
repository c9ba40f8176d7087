"""Earth mover's distance between equal-size surface samples, exact (REFERENCE.md §4: "MMD-EMD" per pair).

EMD(P, G) = (1/N) min over bijections σ of Σ_i ‖p_i − g_σ(i)‖₂, solved exactly by scipy's
linear_sum_assignment on the dense N×N Euclidean cost matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from scout.errors import InvalidInputError
from scout.metrics.contract import UNIT_BALL_DIAMETER, Metric, ScoringPair


def emd_exact(a: np.ndarray, b: np.ndarray) -> float:
    """Mean Euclidean matched distance of the optimal bijection between two equal-size point sets."""
    if len(a) != len(b):
        raise InvalidInputError(f"exact EMD needs equal-size point sets, got {len(a)} and {len(b)}")
    cost = cdist(a, b)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


@dataclass(frozen=True)
class EarthMoversDistance(Metric):
    """Exact EMD on ``n_points`` samples per surface (1024: 2048 costs ~4x more, see benchmarks/bench_scoring.py);
    lower is better, worst value 2 = two points at opposite ends of the unit sphere."""

    n_points: int = 1024
    name = "emd"
    direction = "lower"

    @property
    def params(self) -> dict:
        return {"n_points": self.n_points, "solver": "scipy.optimize.linear_sum_assignment (exact)",
                "cost": "Euclidean", "reduction": "mean matched distance",
                "frame": "unit-sphere (miniball) normalized, registered"}

    @property
    def worst_value(self) -> float:
        return UNIT_BALL_DIAMETER

    def compute(self, pair: ScoringPair) -> float:
        return emd_exact(pair.surface_samples("recon", self.n_points), pair.surface_samples("gt", self.n_points))
