"""SCOUT (paper §3.2, appendices A-C; REFERENCE.md §9b ``scout_proper.py``).

Viewpoint-dependent scores are decoupled into relative performance p-hat (an MLP trained by KL to
tag-smoothed softmax labels over the viewpoint-dependent models only) and image difficulty z-hat (a
ridge regression to a weighted combination of per-model partition-function proxies
z~_j = exp(u_j / T) / p-hat_j, with inverse-variance weights estimated by 5-fold CV over training
objects). Utility = T ln(p-hat_j z-hat) for viewpoint-dependent models; view-invariant methods keep
their own scores, so they can change without retraining.

Numerics: the proxies are built from exp((u - c) / T) with c = max training utility, and the ridge
targets, fit and predictions are scaled back by exp(c / T) in log space. Ridge regression is linear
in its targets and the combination weights are normalised, so this shift leaves the results exactly
as in the reference code (including the clip of z-hat to [1e-8, 1e8]) while avoiding overflow for any
score range. The CV expectation E_j and the weights are likewise computed in log space.
p-hat and the CV statistics are memoised by content (learners/memo.py), so fits that differ only in
z-hat's settings (z_mode, alpha, z_clip: the proxy ablation, the alpha sweep) train the networks once.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import FitData, Router, take
from scout.routing.learners.memo import content_digest, memoized
from scout.routing.learners.networks import (
    fit_mlp, forward_numpy, kl_to_soft_labels, module_arrays, net_seed, rebuild_mlp,
)
from scout.routing.learners.ridge import fit_ridge, ridge_predict
from scout.routing.learners.tag_smoothing import log_softmax, soft_labels
from scout.routing.settings import Setting, choice_setting, float_setting, int_setting, softmax_settings

Z_MODES = ("weighted", "true", "equal", "onehot")
_Z_SETTINGS = frozenset({"alpha", "cv_folds", "z_mode", "z_clip", "view_invariant"})  # z-hat's and the scanners
_WEIGHT_EPS = 1e-8  # both 1e-8 guards of predict_normalization_constants_with_preds


def _logmeanexp(a: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.logaddexp.reduce(a, axis=axis) - np.log(a.shape[axis])


def fold_statistics(U_val: np.ndarray, p_val: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R^2_j, S^2_j, ln E_j) on one validation fold (appendix A).

    R^2_j = corr(p-hat_j, p_j)^2 with p = softmax(u / T) of the unsmoothed utilities (0 where p-hat_j is
    constant), S^2_j = Var(p-hat_j) (ddof 0) and E_j = mean_i z_i^4 / exp(2 u_ij / T), z_i = sum_j exp(u_ij / T).
    """
    p_true = np.exp(log_softmax(U_val, T))
    a = p_val - p_val.mean(axis=0)
    b = p_true - p_true.mean(axis=0)
    denom = np.sqrt((a * a).sum(axis=0) * (b * b).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(denom > 0, (a * b).sum(axis=0) / denom, 0.0)
    log_z = np.logaddexp.reduce(U_val / T, axis=1)
    log_e = _logmeanexp(4.0 * log_z[:, None] - 2.0 * U_val / T, axis=0)
    return r ** 2, p_val.var(axis=0), log_e


def proxy_weights(r2: np.ndarray, s2: np.ndarray, log_e: np.ndarray) -> np.ndarray:
    """w_j ∝ 1 / (S^2_j (1 - R^2_j + 1e-8) E_j + 1e-8), normalised to sum 1 (computed in log space).

    The 1e-8 inside (1 - R^2) is the reference code's guard against R^2 = 1.
    """
    with np.errstate(divide="ignore"):
        log_tau = np.log(s2) + np.log(1.0 - r2 + _WEIGHT_EPS) + log_e
    log_raw = -np.logaddexp(log_tau, np.log(_WEIGHT_EPS))
    return np.exp(log_raw - np.logaddexp.reduce(log_raw))


class ScoutRouter(Router):
    """p-hat (MLP, KL) x z-hat (ridge on weighted proxies); utilities T ln(p-hat z-hat)."""

    name = "scout"
    version = "1"
    settings = softmax_settings(epochs=10) + (
        float_setting("alpha", 1e3, "ridge regularisation of z-hat", low=0),
        int_setting("cv_folds", 5, "folds over training objects that estimate the proxy weights", low=2),
        choice_setting("z_mode", "weighted", Z_MODES, "z-hat target: weighted proxies (the paper), the true z, "
                       "equal weights or the one-hot best-weighted proxy (the appendix's ablation)"),
        Setting("z_clip", "pair", [1e-8, 1e8], "z-hat is clipped to [low, high]"),
    )

    def _beta(self) -> float:
        return float(self.params["beta"]) if self.params["smoothing"] else 1.0

    def _train_p(self, data: FitData, rows: np.ndarray, seed: int):
        """p-hat network on the given training rows (category means from those rows only)."""
        targets = soft_labels(data.U[rows], data.categories[rows], self._beta(), float(self.params["T"]))
        return fit_mlp(data.X[rows], targets, kl_to_soft_labels, self.params, seed)

    def cross_validated_statistics(self, data: FitData, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fold-averaged (R^2, S^2, ln E): KFold(cv_folds, shuffle, random_state=fit seed) over unique objects."""
        from sklearn.model_selection import KFold  # lazy: only training needs scikit-learn

        folds = int(self.params["cv_folds"])
        objects = np.asarray(data.objects, dtype=str)
        unique = np.unique(objects)
        if len(unique) < folds:
            raise InvalidInputError(f"SCOUT estimates its proxy weights by {folds}-fold CV over objects but the "
                                    f"training set has {len(unique)} objects; add objects or lower cv_folds")
        T = float(self.params["T"])
        stats = []
        for _, val_idx in KFold(n_splits=folds, shuffle=True, random_state=data.seed).split(unique):
            val = np.isin(objects, unique[val_idx])
            net = self._train_p(data, ~val, seed)
            p_val = np.exp(log_softmax(forward_numpy(net, data.X[val]), 1.0))
            stats.append(fold_statistics(data.U[val], p_val, T))
        r2, s2, log_e = (np.stack(s) for s in zip(*stats))
        return r2.mean(axis=0), s2.mean(axis=0), _logmeanexp(log_e, axis=0)

    def _weights(self, data: FitData, seed: int, key: tuple) -> np.ndarray | None:
        mode = self.params["z_mode"]
        if mode not in Z_MODES:
            raise InvalidInputError(f"z_mode must be one of {Z_MODES}, got {mode!r}")
        m = data.U.shape[1]
        if mode == "true":
            return None
        if mode == "equal":
            return np.full(m, 1.0 / m)
        r2, s2, log_e = memoized(("scout-cv", *key, self.params["cv_folds"]),
                                 lambda: self.cross_validated_statistics(data, seed))
        self._diagnostics.update(r2=r2.tolist(), s2=s2.tolist(), log_expectation=log_e.tolist())
        weights = proxy_weights(r2, s2, log_e)
        return weights if mode == "weighted" else np.eye(m)[int(np.argmax(weights))]

    def _memo_key(self, data: FitData, seed: int) -> tuple:
        """What p-hat and its CV statistics depend on: the data, the p-hat settings and the seeds (not z-hat's)."""
        p_params = {k: v for k, v in self.params.items() if k not in _Z_SETTINGS}
        return (content_digest(data.X, data.U, data.categories, data.objects),
                json.dumps(p_params, sort_keys=True, default=str), seed, data.seed)

    def _fit_learned(self, data: FitData) -> None:
        seed = net_seed(self.params, data.seed)
        T = float(self.params["T"])
        self._diagnostics: dict[str, Any] = {}
        key = self._memo_key(data, seed)
        arrays = memoized(("scout-p", *key), lambda: module_arrays(
            self._train_p(data, np.ones(len(data.X), dtype=bool), seed)))
        self._m = data.U.shape[1]
        self._net = rebuild_mlp(arrays, data.X.shape[1], self._m, self.params)
        weights = self._weights(data, seed, key)
        self._shift = float(data.U.max())
        scaled = (data.U - self._shift) / T
        if weights is None:  # the true partition function z_i = sum_j exp(u_ij / T), shifted
            target = np.exp(scaled).sum(axis=1)
        else:
            log_p = log_softmax(forward_numpy(self._net, data.X), 1.0)
            target = (np.exp(scaled - log_p) * weights[None, :]).sum(axis=1)
            self._diagnostics["weights"] = weights.tolist()
        self._coef, self._intercept = fit_ridge(data.X, target, float(self.params["alpha"]))

    def log_z(self, X: np.ndarray) -> np.ndarray:
        """ln z-hat per row: ridge prediction, clipped to z_clip, in the unshifted scale."""
        T = float(self.params["T"])
        lo, hi = (float(v) for v in self.params["z_clip"])
        z = ridge_predict(X, self._coef, self._intercept)
        positive = z > 0
        log_z = np.where(positive, np.log(np.where(positive, z, 1.0)) + self._shift / T, -np.inf)
        return np.clip(log_z, np.log(lo), np.log(hi))

    def log_p(self, X: np.ndarray) -> np.ndarray:
        """ln p-hat per row over the viewpoint-dependent models."""
        return log_softmax(forward_numpy(self._net, X), 1.0)

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return float(self.params["T"]) * (self.log_p(X) + self.log_z(X)[:, None])

    @property
    def diagnostics(self) -> dict[str, Any]:
        """Proxy statistics of the last fit: R^2, S^2, ln E, the combination weights, the log-space shift."""
        return {**self._diagnostics, "shift": self._shift}

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {f"p.{k}": v for k, v in module_arrays(self._net).items()}
        arrays.update({"z.coef": self._coef, "z.intercept": np.atleast_1d(self._intercept)})
        return {"m": self._m, "shift": self._shift, "diagnostics": self._diagnostics}, arrays

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._m = int(params["m"])
        self._shift = float(params["shift"])
        self._diagnostics = dict(params["diagnostics"])
        net_arrays = {k[2:]: v for k, v in arrays.items() if k.startswith("p.")}
        self._net = rebuild_mlp(net_arrays, int(self.n_features), self._m, self.params)
        self._coef = np.asarray(take(arrays, "z.coef"), dtype=np.float64)
        self._intercept = np.asarray(take(arrays, "z.intercept"), dtype=np.float64)[0]
