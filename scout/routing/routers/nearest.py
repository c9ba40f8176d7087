"""Brute-force k-nearest-neighbour means in numpy, so a loaded kNN router needs no scikit-learn."""

from __future__ import annotations

import numpy as np

_CHUNK = 64  # query rows per block: the re-ranking pass holds _CHUNK x (2k+8) x d floats


def sq_norms(X: np.ndarray) -> np.ndarray:
    """Row-wise squared Euclidean norms (float32, for the candidate pass)."""
    return np.einsum("nd,nd->n", X, X).astype(np.float32)


def knn_mean(train_X: np.ndarray, train_sqnorm: np.ndarray, train_Y: np.ndarray, X: np.ndarray,
             k: int) -> np.ndarray:
    """Mean of train_Y over the k nearest training rows (Euclidean, uniform weights) of each row of X.

    Hand-written instead of sklearn so that a loaded router needs only numpy: candidates come from a
    float32 distance pass (fast BLAS), then the k nearest among 2k+8 candidates are re-ranked in float64,
    which gives sklearn's neighbours except in exact ties.
    """
    n_train = train_X.shape[0]
    k = min(int(k), n_train)
    n_cand = min(n_train, 2 * k + 8)
    out = np.empty((X.shape[0],) + train_Y.shape[1:], dtype=np.float64)
    for start in range(0, X.shape[0], _CHUNK):
        q = X[start:start + _CHUNK]
        approx = train_sqnorm[None, :] - 2.0 * (q @ train_X.T)  # |q|^2 is constant per row
        if n_cand < n_train:
            cand = np.argpartition(approx, n_cand - 1, axis=1)[:, :n_cand]
        else:
            cand = np.broadcast_to(np.arange(n_train), (q.shape[0], n_train))
        diff = train_X[cand].astype(np.float64) - q.astype(np.float64)[:, None, :]
        exact = np.einsum("qcd,qcd->qc", diff, diff)
        order = np.argsort(exact, axis=1, kind="stable")[:, :k]
        nearest = np.take_along_axis(cand, order, axis=1)
        out[start:start + _CHUNK] = train_Y[nearest].mean(axis=1)
    return out
