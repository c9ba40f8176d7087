"""Reference routers: input-agnostic mean, always-the-same-model, and the oracle (true scores).

``mean`` is the paper's input-agnostic baseline (column means of the training scores, tiled);
``always`` picks one fixed column whatever the image and costs (the "MP-<model>" rows), and fails
when that model is excluded (+inf); ``oracle`` needs the true scores of the inputs, so it offers
predict_utilities_oracle(S) / select_oracle(S, costs) instead of predicting from features.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scout.errors import InvalidInputError, ScoutError
from scout.routing.base import FitData, Router, check_costs, select_by_utility, take, to_utility
from scout.routing.settings import Setting


class MeanRouter(Router):
    """Utility of model j = mean training utility of j, for every image."""

    name = "mean"
    version = "1"

    def _fit_learned(self, data: FitData) -> None:
        self._means = data.U.mean(axis=0)

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return np.tile(self._means, (X.shape[0], 1))

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {}, {"means": self._means}

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._means = np.asarray(take(arrays, "means"), dtype=np.float64)


class AlwaysRouter(Router):
    """Always the column named ``model`` (a model name, or a column index as int or digit string)."""

    name = "always"
    version = "1"
    couples_view_invariant = True  # it scores every column itself: 0 for its model, -inf for the others
    settings = (Setting("model", "text", None, "the column to always choose: a model name or a column index",
                        optional=True),)

    def _needs_dependent_columns(self) -> bool:
        return False

    def _fit_learned(self, data: FitData) -> None:
        model = self.params["model"]
        names = [c.name for c in self.columns]
        if isinstance(model, str) and model in names:
            self._index = names.index(model)
        elif isinstance(model, int) or (isinstance(model, str) and model.isdigit()):
            self._index = int(model)
        else:
            raise InvalidInputError(f"always: model {model!r} is not one of the columns {names} nor a column index")
        if not 0 <= self._index < len(names):
            raise InvalidInputError(f"always: column index {self._index} is outside 0..{len(names) - 1}")

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        out = np.full((X.shape[0], len(self.columns)), -np.inf)
        out[:, self._index] = 0.0
        return out

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"index": self._index}, {}

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._index = int(params["index"])


class OracleNeedsScoresError(ScoutError):
    """The oracle router was asked to predict from features alone."""


class OracleRouter(Router):
    """Chooses with the true scores: utilities = u(S) for every column."""

    name = "oracle"
    version = "1"
    couples_view_invariant = True

    def _needs_dependent_columns(self) -> bool:
        return False

    def _fit_learned(self, data: FitData) -> None:
        """Nothing to learn: fit only records the columns and the score direction."""

    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        raise OracleNeedsScoresError("the oracle routes with the true scores: call predict_utilities_oracle(S) or "
                                     "select_oracle(S, costs) with the n x k score matrix of the inputs")

    def predict_utilities_oracle(self, S: np.ndarray) -> np.ndarray:
        """True utilities of the n x k raw score matrix S (columns in training order)."""
        self._require_fitted()
        S = np.asarray(S, dtype=np.float64)
        if S.ndim != 2 or S.shape[1] != len(self.columns):
            raise InvalidInputError(f"oracle needs an n x {len(self.columns)} score matrix, got shape {S.shape}")
        return to_utility(S, bool(self.higher_is_better))

    def select_oracle(self, S: np.ndarray, costs: np.ndarray) -> np.ndarray:
        """argmax_j(u_ij - c_j) with the true utilities."""
        return select_by_utility(self.predict_utilities_oracle(S), check_costs(costs, len(self.columns)))

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {}, {}

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Nothing learned to restore."""
