"""MLP regression baseline (RouterBench; REFERENCE.md §9b ``MLPNN``): MSE on the raw scores of each model."""

from __future__ import annotations

from typing import Any

import numpy as np
from torch import nn

from scout.routing.base import FitData, Router
from scout.routing.learners.networks import fit_mlp, forward_numpy, module_arrays, net_seed, rebuild_mlp
from scout.routing.settings import network_settings


class MLPRouter(Router):
    """d->128->128->k1 MLP predicting raw scores, Adam 5e-4, 10 epochs; utilities by direction."""

    name = "mlp"
    version = "1"
    settings = network_settings(lr=5e-4, epochs=10)

    def _fit_learned(self, data: FitData) -> None:
        self._m, self._sign = data.S.shape[1], data.sign
        self._net = fit_mlp(data.X, data.S, nn.functional.mse_loss, self.params, net_seed(self.params, data.seed))

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return self._sign * forward_numpy(self._net, X)

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"m": self._m, "sign": self._sign}, module_arrays(self._net)

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._m, self._sign = int(params["m"]), float(params["sign"])
        self._net = rebuild_mlp(arrays, int(self.n_features), self._m, self.params)
