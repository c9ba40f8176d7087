"""Route one image on a robot: load a router artifact, extract features, apply costs, pick a model.

Imports only scout.*, numpy, safetensors and PIL (scipy through the handcrafted features), and torch
only for a neural router or a backbone extractor (tests/test_runtime_imports.py); no Prefect, DuckDB or
scikit-learn. Costs can be per-model ({"trellis": 0.2}), weights of the
models' named costs stored in the artifact ({"latency_s": 0.01} or "latency_s=0.01,gpu_memory_gb<=16"),
an explicit vector in model order, or None (quality only); budgets set +inf where a model breaks
them. ``extra_scanners`` adds view-invariant methods for this call without retraining (decoupled
routers only). Inputs: the artifact records what its features read in training (rgb, mask, depth,
elevation); a call that lacks one of them is refused, naming it, since features computed without it are unlike
any the router saw (a router trained with `scout train --inputs rgb` needs only the image).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scout.errors import ArtifactError, InvalidInputError
from scout.features.base import Extractor, read_image
from scout.features.inputs import HOW_TO_GIVE, given_inputs
from scout.features.registry import get_extractor
from scout.routing.base import Router, check_costs, check_features, select_by_utility
from scout.routing.runtime.artifact import LoadedRouter, load_router
from scout.routing.runtime.costs import Budget, resolve_costs
from scout.routing.view_invariant import ViewInvariantScore

Costs = str | Mapping[str, float] | Sequence[float] | np.ndarray | None
Scanner = float | ViewInvariantScore | Mapping[str, Any]


@dataclass(frozen=True)
class Decision:
    """The chosen model and what the choice was made from."""

    model: str
    index: int
    utilities: dict[str, float]  # predicted utility per model (higher is better), before costs
    costs_applied: dict[str, float]


class RouterRuntime:
    """A loaded router with its feature extractor and the models' declared costs."""

    def __init__(self, loaded: LoadedRouter, extractor: Extractor) -> None:
        meta = loaded.meta
        if (extractor.name, extractor.version) != (meta.feature_extractor, meta.feature_extractor_version):
            raise ArtifactError(f"router {loaded.path} was trained on features {meta.feature_extractor!r} version "
                                f"{meta.feature_extractor_version!r}, but the extractor is {extractor.name!r} version "
                                f"{extractor.version!r}; use the same extractor or retrain")
        self.loaded = loaded
        self.router: Router = loaded.router
        self.extractor = extractor
        self.model_costs: dict[str, dict[str, float]] = {k: dict(v) for k, v in meta.model_costs.items()}

    @property
    def models(self) -> list[str]:
        return self.router.names

    @property
    def inputs(self) -> list[str] | None:
        """What the router's features read in training (None: an artifact from before scout recorded it)."""
        return self.loaded.meta.feature_inputs

    def features(self, image: str | Path | np.ndarray, mask: np.ndarray | None = None,
                 depth: np.ndarray | None = None, camera_elevation: float | None = None) -> np.ndarray:
        """The 1 x d feature row of one image; refuses a call lacking an input the router was trained with."""
        pixels = read_image(image)
        missing = [name for name in self.inputs or [] if name not in given_inputs(pixels, mask, depth,
                                                                                   camera_elevation)]
        if missing:
            raise InvalidInputError(
                f"router {self.loaded.path} was trained on features of {', '.join(self.inputs or [])}, but this call "
                f"gives no {', '.join(missing)}: pass {'; '.join(HOW_TO_GIVE[m] for m in missing)} — or train a "
                f"router on what the robot has (`scout train --inputs rgb` or `--inputs rgb,mask`)")
        return self.extractor.extract(pixels, mask=mask, depth=depth, camera_elevation=camera_elevation)[None, :]

    def route(self, image: str | Path | np.ndarray, costs: Costs = None, mask: np.ndarray | None = None,
              depth: np.ndarray | None = None, camera_elevation: float | None = None,
              budgets: str | Mapping[str, float] | Sequence[Budget] | None = None,
              extra_scanners: Mapping[str, Scanner] | None = None) -> Decision:
        """Pick the model for one image (a file path or an H x W x 3/4 array) under ``costs`` and ``budgets``."""
        return self.route_features(self.features(image, mask, depth, camera_elevation), costs, budgets,
                                   extra_scanners)

    def route_features(self, features: np.ndarray, costs: Costs = None,
                       budgets: str | Mapping[str, float] | Sequence[Budget] | None = None,
                       extra_scanners: Mapping[str, Scanner] | None = None) -> Decision:
        """route() for an already extracted feature vector (d,) or row (1 x d)."""
        router, model_costs = self._with_scanners(extra_scanners or {})
        X = check_features(np.atleast_2d(features), router.n_features)
        if X.shape[0] != 1:
            raise InvalidInputError(f"route_features takes one image's features, got {X.shape[0]} rows")
        c = check_costs(resolve_costs(costs, router.names, model_costs, budgets), len(router.names))
        router.check_supported_costs(c)
        utilities = router.predict_utilities(X)
        index = int(select_by_utility(utilities, c)[0])
        return Decision(model=router.names[index], index=index,
                        utilities=dict(zip(router.names, utilities[0].tolist())),
                        costs_applied=dict(zip(router.names, c.tolist())))

    def _with_scanners(self, scanners: Mapping[str, Scanner]) -> tuple[Router, dict[str, dict[str, float]]]:
        router, model_costs = self.router, dict(self.model_costs)
        for name, scanner in scanners.items():
            if isinstance(scanner, Mapping):
                if "score" not in scanner:
                    raise InvalidInputError(f"extra scanner {name!r} needs a 'score' (raw metric value or scorer)")
                model_costs[name] = dict(scanner.get("costs", {}))
                scanner = scanner["score"]
            router = router.with_view_invariant(name, scanner)
        return router, model_costs


def load(path: str | Path, weights_dir: str | Path | None = None) -> RouterRuntime:
    """Load a router artifact and the feature extractor it was trained with (backbone weights from local files)."""
    loaded = load_router(path)
    return RouterRuntime(loaded, get_extractor(loaded.meta.feature_extractor, weights_dir))
