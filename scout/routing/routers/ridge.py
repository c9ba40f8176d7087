"""Ridge regression fitted with scikit-learn and applied with numpy, so a loaded router needs no sklearn."""

from __future__ import annotations

import numpy as np


def fit_ridge(X: np.ndarray, Y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(coef, intercept) of sklearn ``Ridge(alpha)`` on X -> Y; Y is n or n x m."""
    from sklearn.linear_model import Ridge  # lazy: only training needs scikit-learn

    model = Ridge(alpha=float(alpha)).fit(X, Y)
    return np.asarray(model.coef_, dtype=np.float64), np.asarray(model.intercept_, dtype=np.float64)


def ridge_predict(X: np.ndarray, coef: np.ndarray, intercept: np.ndarray) -> np.ndarray:
    """X @ coef.T + intercept in float64 (n, or n x m when coef is m x d)."""
    return np.asarray(X, dtype=np.float64) @ coef.T + intercept
