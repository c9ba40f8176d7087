"""The routing data an evaluation runs on: features, raw scores and per-row metadata, checked once."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import VIEWPOINT_DEPENDENT
from scout.routing.evaluation.grids import check_kinds, dependent_columns


@dataclass(frozen=True)
class RoutingData:
    """One metric's score matrix: n views x k models, with features and each view's object, category, elevation,
    dataset. ``S`` holds raw metric values (utilities are derived with ``higher_is_better``)."""

    X: np.ndarray
    S: np.ndarray
    objects: np.ndarray
    categories: np.ndarray | None
    kinds: tuple[str, ...]
    names: tuple[str, ...]
    higher_is_better: bool = False
    elevations: np.ndarray | None = None  # degrees, NaN where unknown
    datasets: np.ndarray | None = None  # needed by the cross-dataset split only
    metric: str | None = None

    def __post_init__(self) -> None:
        n = len(self.S)
        if np.ndim(self.X) != 2 or np.ndim(self.S) != 2 or len(self.X) != n:
            raise InvalidInputError(f"features {np.shape(self.X)} and scores {np.shape(self.S)} must be n×d and n×k "
                                    "with the same n")
        object.__setattr__(self, "kinds", check_kinds(self.kinds, self.S.shape[1]))
        object.__setattr__(self, "names", tuple(str(m) for m in self.names))
        if len(self.names) != self.S.shape[1]:
            raise InvalidInputError(f"{len(self.names)} model names for {self.S.shape[1]} score columns")
        for what in ("objects", "categories", "elevations", "datasets"):
            value = getattr(self, what)
            if value is not None and len(value) != n:
                raise InvalidInputError(f"{what} has {len(value)} entries for {n} score rows; give one per row")

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any], metric: str | None = None) -> "RoutingData":
        """From a mapping with the keys the evaluate flow stores (X, S, objects, categories, kinds, models,
        higher_is_better, and optionally elevations, datasets)."""
        missing = sorted({"X", "S", "objects", "kinds", "models", "higher_is_better"} - set(arrays))
        if missing:
            raise InvalidInputError(f"routing data lacks arrays {missing}; store X, S, objects, categories, kinds, "
                                    "models and higher_is_better")
        optional = {k: np.asarray(arrays[k]) for k in ("categories", "elevations", "datasets") if k in arrays}
        return cls(np.asarray(arrays["X"]), np.asarray(arrays["S"], dtype=np.float64), np.asarray(arrays["objects"]),
                   optional.get("categories"), tuple(str(k) for k in arrays["kinds"]),
                   tuple(str(m) for m in arrays["models"]), bool(np.asarray(arrays["higher_is_better"])),
                   optional.get("elevations"), optional.get("datasets"), metric)

    def rows(self, mask: np.ndarray) -> "RoutingData":
        """The rows where ``mask`` is true (or the listed row indices)."""
        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else np.asarray(a)[mask]
        return replace(self, X=self.X[mask], S=self.S[mask], objects=self.objects[mask],
                       categories=pick(self.categories), elevations=pick(self.elevations),
                       datasets=pick(self.datasets))

    def columns(self, indices: Sequence[int]) -> "RoutingData":
        """Only the listed model columns."""
        idx = list(indices)
        return replace(self, S=self.S[:, idx], kinds=tuple(self.kinds[j] for j in idx),
                       names=tuple(self.names[j] for j in idx))

    def dependent_only(self) -> "RoutingData":
        """The viewpoint-dependent columns only (measured scanner columns dropped)."""
        return self.columns(dependent_columns(self.kinds))

    @property
    def has_invariant(self) -> bool:
        return any(k != VIEWPOINT_DEPENDENT for k in self.kinds)

    def protocol_args(self) -> dict[str, Any]:
        """Keyword arguments of evaluate_seed / fit_split for this data."""
        return {"X": self.X, "S": self.S, "objects": self.objects, "categories": self.categories,
                "kinds": self.kinds, "higher_is_better": self.higher_is_better, "model_names": self.names,
                "datasets": self.datasets}
