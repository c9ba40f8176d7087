"""The router contract: fit on (image features, score matrix), predict utilities, select under a cost vector.

Utilities are on one scale for every router: u = S for higher-is-better metrics and u = -S for
lower-is-better ones (REFERENCE.md §9b ``convert_to_utility``). A router learns the columns it
learns (the viewpoint-dependent ones, or all of them for routers that couple view-invariant methods
into their softmax) and scores every other column with a ViewInvariantScore, so scanners can be
added, removed or re-scored without retraining (paper §3.2).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from scout.errors import ArtifactError, InvalidInputError, ScoutError
from scout.ids import check_model_name
from scout.routing.settings import Setting, check_params
from scout.routing.view_invariant import (
    FixedScore,
    ViewInvariantScore,
    make_view_invariant_scorer,
    scorer_from_state,
)

VIEWPOINT_DEPENDENT = "viewpoint_dependent"
VIEW_INVARIANT = "view_invariant"
KINDS = (VIEWPOINT_DEPENDENT, VIEW_INVARIANT)


VIEW_INVARIANT_SETTING = Setting(
    "view_invariant", "scorer", "mean", "score of view-invariant columns: training mean, perfect, ridge or kNN on "
    "per-object features, or a fixed raw value")


class UnsupportedCostError(InvalidInputError):
    """The router ranks models but cannot trade quality against arbitrary costs (ZOOTER, RouterDC)."""


class InfeasibleCostsError(InvalidInputError):
    """Every model is ruled out (cost +inf, or no score) for some input."""


class RetrainRequiredError(ScoutError):
    """The change asked for (e.g. a new view-invariant method) needs the router to be trained again."""


class NotFittedError(ScoutError):
    """A router was asked to predict before it was fitted."""


@dataclass(frozen=True)
class Column:
    """One candidate model: its name and whether its score depends on the robot's view."""

    name: str
    kind: str


@dataclass(frozen=True)
class FitData:
    """What a router fits its learned part on: features and the learned columns as raw scores and utilities."""

    X: np.ndarray  # n x d float32
    S: np.ndarray  # n x m raw scores of the learned columns (float64)
    U: np.ndarray  # n x m utilities (higher is better)
    kinds: tuple[str, ...]  # kind of each learned column
    objects: np.ndarray
    categories: np.ndarray
    higher_is_better: bool
    seed: int

    @property
    def sign(self) -> float:
        return 1.0 if self.higher_is_better else -1.0


def to_utility(S: np.ndarray, higher_is_better: bool) -> np.ndarray:
    """u = S (higher is better) or -S (lower is better)."""
    S = np.asarray(S, dtype=np.float64)
    return S if higher_is_better else -S


def check_costs(costs: np.ndarray | Sequence[float], k: int) -> np.ndarray:
    """A cost vector of length k with finite or +inf entries, as float64."""
    c = np.asarray(costs, dtype=np.float64)
    if c.shape != (k,):
        raise InvalidInputError(f"cost vector must have shape ({k},) (one cost per model column), got {c.shape}")
    bad = np.isnan(c) | (c == -np.inf)
    if bad.any():
        raise InvalidInputError(f"cost vector entries must be finite or +inf; entries {np.flatnonzero(bad).tolist()} "
                                f"are {c[bad].tolist()}")
    return c


def select_by_utility(U: np.ndarray, costs: np.ndarray) -> np.ndarray:
    """argmax_j(U_ij - c_j) per row, ties to the lowest index (numpy argmax); no feasible model raises."""
    c = check_costs(costs, U.shape[1])
    with np.errstate(invalid="ignore"):  # -inf utility minus +inf cost is -inf, never nan here
        net = U - c[None, :]
    net = np.where(np.isnan(net), -np.inf, net)
    choice = np.argmax(net, axis=1)
    stuck = ~np.isfinite(net[np.arange(len(net)), choice]) if len(net) else np.zeros(0, bool)
    if stuck.any():
        raise InfeasibleCostsError(
            f"no model is feasible for {int(stuck.sum())} of {len(net)} inputs (first row {int(np.flatnonzero(stuck)[0])}):"
            f" every column has cost +inf or no score; costs were {c.tolist()}. Relax a budget or add a model")
    return choice


def _as_str_array(values: Sequence[Any] | np.ndarray, n: int, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=object)
    if arr.shape != (n,):
        raise InvalidInputError(f"{what} must have one entry per row ({n}), got shape {arr.shape}")
    return arr


def check_features(X: np.ndarray, d: int | None = None) -> np.ndarray:
    """An n x d float32 feature matrix with finite entries."""
    X = np.asarray(X)
    if X.ndim != 2:
        raise InvalidInputError(f"features must be a 2-D array (n x d), got shape {X.shape}")
    if d is not None and X.shape[1] != d:
        raise InvalidInputError(f"features have {X.shape[1]} columns but the router was trained on {d}; use the "
                                "same feature extractor (name and version) as at training time")
    X = np.ascontiguousarray(X, dtype=np.float32)
    if not np.isfinite(X).all():
        raise InvalidInputError("features contain nan or inf; fix the extractor output before routing")
    return X


class Router(ABC):
    """Fit on (X, S); predict an n x k utility matrix; select argmax_j(û_ij - c_j)."""

    name: ClassVar[str]
    version: ClassVar[str]
    settings: ClassVar[tuple[Setting, ...]] = ()  # the router's tunables; see scout/routing/settings.py
    cost_aware: ClassVar[bool] = True  # False: ranks models only (costs must be 0 or +inf)
    couples_view_invariant: ClassVar[bool] = False  # True: the learned part covers every column

    def __init__(self, **params: Any) -> None:
        self.params: dict[str, Any] = check_params(self.name, self.declared_settings(), params)
        self.origin: dict[str, Any] = {}  # how the settings were chosen (metric, profile, overrides): make_router
        self.columns: tuple[Column, ...] = ()
        self.higher_is_better: bool | None = None
        self.n_features: int | None = None
        self._scorers: dict[str, ViewInvariantScore] = {}

    @classmethod
    def declared_settings(cls) -> tuple[Setting, ...]:
        """The router's settings, plus the view-invariant scorer when it is decoupled."""
        return cls.settings + (() if cls.couples_view_invariant else (VIEW_INVARIANT_SETTING,))

    @classmethod
    def all_defaults(cls) -> dict[str, Any]:
        """Every setting with its declared default."""
        return {s.name: s.default for s in cls.declared_settings()}

    def settings_record(self) -> dict[str, Any]:
        """The settings used, for a run row and the artifact: every value, and the metric, profile and overrides."""
        return {"router": self.name, "version": self.version, "values": dict(self.params),
                "metric": self.origin.get("metric"), "profile": self.origin.get("profile"),
                "overrides": dict(self.origin.get("overrides", {}))}

    # ----------------------------------------------------------------------------------- subclass hooks
    @abstractmethod
    def _fit_learned(self, data: FitData) -> None:
        """Fit the learned columns."""

    @abstractmethod
    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        """n x m utilities of the learned columns."""

    @abstractmethod
    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON-able parameters and arrays of the learned part."""

    @abstractmethod
    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Inverse of _learned_state."""

    def check_supported_costs(self, costs: np.ndarray) -> None:
        """Refuse cost vectors the router cannot honour (rank-only routers take only 0 and +inf)."""
        if not self.cost_aware and not np.isin(costs, (0.0, np.inf)).all():
            raise UnsupportedCostError(
                f"router {self.name!r} only ranks models, so it supports costs of 0 (allowed) or +inf (excluded), "
                f"as in the C0 subspace; got {costs.tolist()}. Use a cost-aware router (scout, scout-nodc, mlp, "
                "knn, lr, mf, mean) for other cost vectors")

    # ------------------------------------------------------------------------------------- public API
    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    @property
    def kinds(self) -> list[str]:
        return [c.kind for c in self.columns]

    def _learned_indices(self) -> list[int]:
        return [j for j, c in enumerate(self.columns)
                if self.couples_view_invariant or c.kind == VIEWPOINT_DEPENDENT]

    def fit(self, X: np.ndarray, S: np.ndarray, objects: np.ndarray, categories: np.ndarray | None,
            kinds: Sequence[str], higher_is_better: bool, seed: int = 0,
            names: Sequence[str] | None = None) -> "Router":
        """Train on features X (n x d) and raw scores S (n x k); ``names`` default to m0..m{k-1}.

        ``categories`` (one tag per row, None for unknown) drive tag smoothing; None means no tags at all.
        """
        X = check_features(X)
        S = np.asarray(S, dtype=np.float64)
        n = X.shape[0]
        if S.ndim != 2 or S.shape[0] != n:
            raise InvalidInputError(f"scores must be n x k with n = {n} rows like the features, got {S.shape}")
        if not np.isfinite(S).all():
            raise InvalidInputError("scores contain nan or inf; score failed reconstructions with the metric's worst "
                                    "value instead (DESIGN.md, failures are rows too)")
        k = S.shape[1]
        kinds = tuple(kinds)
        if len(kinds) != k or any(kd not in KINDS for kd in kinds):
            raise InvalidInputError(f"kinds must list one of {KINDS} per score column ({k}), got {kinds}")
        names = [f"m{j}" for j in range(k)] if names is None else [check_model_name(str(nm))
                                                                  for nm in names]
        if len(names) != k or len(set(names)) != k:
            raise InvalidInputError(f"names must be {k} distinct model names, got {names}")
        self.columns = tuple(Column(nm, kd) for nm, kd in zip(names, kinds))
        self.higher_is_better = bool(higher_is_better)
        self.n_features = X.shape[1]
        learned = self._learned_indices()
        if not any(kinds[j] == VIEWPOINT_DEPENDENT for j in learned) and self._needs_dependent_columns():
            raise InvalidInputError(f"router {self.name!r} needs at least one viewpoint-dependent column; kinds={kinds}")
        data = FitData(X=X, S=S[:, learned], U=to_utility(S[:, learned], self.higher_is_better),
                            kinds=tuple(kinds[j] for j in learned),
                            objects=_as_str_array(objects, n, "objects"),
                            categories=(np.full(n, None, dtype=object) if categories is None
                                        else _as_str_array(categories, n, "categories")),
                            higher_is_better=self.higher_is_better, seed=int(seed))
        self._fit_learned(data)
        self._scorers = {}
        for j, col in enumerate(self.columns):
            if j not in learned:
                scorer = make_view_invariant_scorer(self.params["view_invariant"], self.higher_is_better)
                self._scorers[col.name] = scorer.fit(X, S[:, j], data.objects)
        return self

    def _needs_dependent_columns(self) -> bool:
        return True

    def _require_fitted(self) -> None:
        if not self.columns:
            raise NotFittedError(f"router {self.name!r} is not fitted; call fit(...) or load an artifact first")

    def predict_utilities(self, X: np.ndarray) -> np.ndarray:
        """n x k predicted utilities (higher is better), columns in training order."""
        self._require_fitted()
        X = check_features(X, self.n_features)
        out = np.empty((X.shape[0], len(self.columns)), dtype=np.float64)
        learned = self._learned_indices()
        out[:, learned] = self._predict_learned(X)
        for j, col in enumerate(self.columns):
            if j not in learned:
                out[:, j] = to_utility(self._scorers[col.name].predict(X), bool(self.higher_is_better))
        return out

    def select(self, X: np.ndarray, costs: np.ndarray | Sequence[float]) -> np.ndarray:
        """Column index argmax_j(û_ij - c_j) for each row of X."""
        self._require_fitted()
        c = check_costs(costs, len(self.columns))
        self.check_supported_costs(c)
        return select_by_utility(self.predict_utilities(X), c)

    # ------------------------------------------------------------------- view-invariant methods (no retraining)
    def _refuse_if_coupled(self, action: str) -> None:
        if self.couples_view_invariant:
            raise RetrainRequiredError(
                f"router {self.name!r} learns every column jointly, so {action} needs retraining; "
                "the decoupled 'scout' router (or a regression baseline) takes view-invariant methods at run time")

    def with_view_invariant(self, name: str, scorer: float | ViewInvariantScore) -> "Router":
        """A copy that also offers view-invariant method ``name`` (or re-scores it); the learned part is shared.

        ``scorer`` is a raw score (the paper's fixed-score approximation) or a fitted ViewInvariantScore.
        """
        self._require_fitted()
        self._refuse_if_coupled(f"adding view-invariant method {name!r}")
        check_model_name(name)
        existing = {c.name: c for c in self.columns}
        if name in existing and existing[name].kind != VIEW_INVARIANT:
            raise InvalidInputError(f"{name!r} is a viewpoint-dependent column of this router; pick another name")
        if not isinstance(scorer, ViewInvariantScore):
            scorer = FixedScore(float(scorer))
        clone = copy.copy(self)
        clone._scorers = {**self._scorers, name: scorer}
        if name not in existing:
            clone.columns = self.columns + (Column(name, VIEW_INVARIANT),)
        return clone

    def without_view_invariant(self, name: str) -> "Router":
        """A copy without view-invariant method ``name``; the learned part is shared."""
        self._require_fitted()
        self._refuse_if_coupled(f"removing view-invariant method {name!r}")
        if name not in self._scorers:
            raise InvalidInputError(f"{name!r} is not a view-invariant column of this router; "
                                    f"those are {sorted(self._scorers)}")
        clone = copy.copy(self)
        clone._scorers = {k: v for k, v in self._scorers.items() if k != name}
        clone.columns = tuple(c for c in self.columns if c.name != name)
        return clone

    # ------------------------------------------------------------------------------------- persistence
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON-able parameters and named arrays that from_state turns back into the same router."""
        self._require_fitted()
        learned_params, learned_arrays = self._learned_state()
        params: dict[str, Any] = {
            "router": self.name, "version": self.version, "params": self.params,
            "columns": [{"name": c.name, "kind": c.kind} for c in self.columns],
            "higher_is_better": self.higher_is_better, "n_features": self.n_features,
            "learned": learned_params, "view_invariant": [], "origin": self.origin,
        }
        arrays = {f"learned.{key}": np.ascontiguousarray(val) for key, val in learned_arrays.items()}
        for i, (col_name, scorer) in enumerate(self._scorers.items()):
            s_params, s_arrays = scorer.state()
            params["view_invariant"].append({"column": col_name, **s_params})
            arrays.update({f"view_invariant.{i}.{key}": np.ascontiguousarray(v) for key, v in s_arrays.items()})
        return params, arrays

    @classmethod
    def from_state(cls, params: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> "Router":
        """Rebuild a router from state(); a foreign or incomplete state raises ArtifactError."""
        try:
            if params["router"] != cls.name or params["version"] != cls.version:
                raise ArtifactError(f"state is for router {params['router']!r} version {params['version']!r}, "
                                    f"but this is {cls.name!r} version {cls.version!r}; retrain or use the matching "
                                    "scout version")
            router = cls(**params["params"])
            router.origin = dict(params.get("origin", {}))
            router.columns = tuple(Column(c["name"], c["kind"]) for c in params["columns"])
            router.higher_is_better = bool(params["higher_is_better"])
            router.n_features = int(params["n_features"])
            router._restore_learned(params["learned"], _subset(arrays, "learned."))
            for i, entry in enumerate(params["view_invariant"]):
                entry = dict(entry)
                column = entry.pop("column")
                router._scorers[column] = scorer_from_state(entry, _subset(arrays, f"view_invariant.{i}."))
        except ArtifactError:
            raise
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise ArtifactError(f"router state for {cls.name!r} is incomplete or malformed: {exc!r}") from exc
        missing = [c.name for j, c in enumerate(router.columns)
                   if j not in router._learned_indices() and c.name not in router._scorers]
        if missing:
            raise ArtifactError(f"router state has no view-invariant scorer for columns {missing}")
        return router


def _subset(arrays: Mapping[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    return {key[len(prefix):]: val for key, val in arrays.items() if key.startswith(prefix)}


def take(arrays: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    """arrays[key], or an ArtifactError naming the missing key."""
    if key not in arrays:
        raise ArtifactError(f"router state is missing array {key!r} (have {sorted(arrays)[:8]}...)")
    return np.asarray(arrays[key])
