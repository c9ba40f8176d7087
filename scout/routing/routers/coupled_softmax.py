"""Softmax routers over every column, view-invariant ones included (REFERENCE.md §9b ``scout_no_decouple``).

``scout-nodc`` appends the view-invariant columns to the scores before training, so one softmax
covers all k options, trains 25 epochs and uses T ln p-hat as utility (the constant ln z cancels
in argmax only when costs are equal, which is what the decoupled SCOUT fixes). ``zooter`` is the
same network used as ZOOTER is (Lu et al. 2024): rank the options and take the top one, so it
supports only the C0-style cost vectors (0 = allowed, +inf = excluded). The reference repository has
no ZOOTER script; the paper's ZOOTER C0 row equals the no-decoupling row, i.e. this model. Both
routers train the same network on the same data, so the trained weights are memoised
(learners/memo.py) and the second of the two fitted on a seed's rows reuses the first one's.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from scout.routing.base import FitData, Router
from scout.routing.learners.memo import content_digest, memoized
from scout.routing.learners.networks import (
    fit_mlp, forward_numpy, kl_to_soft_labels, module_arrays, net_seed, rebuild_mlp,
)
from scout.routing.learners.tag_smoothing import log_softmax, soft_labels
from scout.routing.settings import softmax_settings


class ScoutNoDecoupleRouter(Router):
    """p-hat over all k columns (tag-smoothed KL); utility T ln p-hat."""

    name = "scout-nodc"
    version = "1"
    couples_view_invariant = True
    settings = softmax_settings(epochs=25)

    def _fit_learned(self, data: FitData) -> None:
        beta = float(self.params["beta"]) if self.params["smoothing"] else 1.0
        targets = soft_labels(data.U, data.categories, beta, float(self.params["T"]))
        self._k = data.U.shape[1]
        seed = net_seed(self.params, data.seed)
        key = ("softmax-net", content_digest(data.X, targets), json.dumps(self.params, sort_keys=True, default=str), seed)
        arrays = memoized(key, lambda: module_arrays(fit_mlp(data.X, targets, kl_to_soft_labels, self.params, seed)))
        self._net = rebuild_mlp(arrays, data.X.shape[1], self._k, self.params)

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return float(self.params["T"]) * log_softmax(forward_numpy(self._net, X), 1.0)

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"k": self._k}, module_arrays(self._net)

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._k = int(params["k"])
        self._net = rebuild_mlp(arrays, int(self.n_features), self._k, self.params)


class ZooterRouter(ScoutNoDecoupleRouter):
    """ZOOTER: the same softmax network, routing by its top-ranked allowed option (C0 costs only)."""

    name = "zooter"
    version = "1"
    cost_aware = False
