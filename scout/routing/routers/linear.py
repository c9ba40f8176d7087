"""Linear (ridge) regression baseline (Li 2025; REFERENCE.md §9b: sklearn Ridge(alpha=1e4) per model)."""

from __future__ import annotations

from typing import Any

import numpy as np

from scout.routing.base import FitData, Router, take
from scout.routing.learners.ridge import fit_ridge, ridge_predict
from scout.routing.learners.tag_smoothing import smooth_by_category
from scout.routing.settings import float_setting


class LinearRouter(Router):
    """One ridge regression of the raw scores per model (a multi-output fit is the same); utilities by direction."""

    name = "lr"
    version = "1"
    settings = (float_setting("alpha", 1e4, "ridge regularisation", low=0),
                float_setting("beta", 1.0, "tag smoothing of the targets (1 = none; the paper's Table 9 ablation)",
                              low=0, high=1))

    def _fit_learned(self, data: FitData) -> None:
        targets = smooth_by_category(data.S, data.categories, float(self.params["beta"]))
        self._coef, self._intercept = fit_ridge(data.X, targets, float(self.params["alpha"]))
        self._sign = data.sign

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return self._sign * ridge_predict(X, self._coef, self._intercept)

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"sign": self._sign}, {"coef": self._coef, "intercept": self._intercept}

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._sign = float(params["sign"])
        self._coef = np.asarray(take(arrays, "coef"), dtype=np.float64)
        self._intercept = np.asarray(take(arrays, "intercept"), dtype=np.float64)
