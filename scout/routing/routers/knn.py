"""kNN router (Li 2025; REFERENCE.md §9b: sklearn KNeighborsRegressor(n_neighbors=40), uniform, Euclidean)."""

from __future__ import annotations

from typing import Any

import numpy as np

from scout.routing.base import FitData, Router, take
from scout.routing.learners.nearest import knn_mean, sq_norms
from scout.routing.learners.tag_smoothing import smooth_by_category
from scout.routing.settings import float_setting, int_setting


class KNNRouter(Router):
    """Per-model utility = mean raw score of the k nearest training images (then signed to utility)."""

    name = "knn"
    version = "1"
    settings = (int_setting("k", 40, "neighbours averaged", low=1),
                float_setting("beta", 1.0, "tag smoothing of the targets (1 = none; the paper's Table 9 ablation)",
                              low=0, high=1))

    def _fit_learned(self, data: FitData) -> None:
        self._train_X = data.X
        self._train_sqnorm = sq_norms(data.X)
        self._train_Y = smooth_by_category(data.S, data.categories, float(self.params["beta"]))
        self._sign = data.sign

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return self._sign * knn_mean(self._train_X, self._train_sqnorm, self._train_Y, X, int(self.params["k"]))

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"sign": self._sign}, {"train_X": self._train_X, "train_Y": self._train_Y}

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._sign = float(params["sign"])
        self._train_X = np.ascontiguousarray(take(arrays, "train_X"), dtype=np.float32)
        self._train_Y = np.asarray(take(arrays, "train_Y"), dtype=np.float64)
        self._train_sqnorm = sq_norms(self._train_X)
