"""Routers by name: one dict, one factory (``make_router``), as RouteLLM's controller does."""

from __future__ import annotations

from typing import Any

from scout.errors import InvalidInputError
from scout.routing.base import Router
from scout.routing.defaults import metric_defaults
from scout.routing.routers.coupled_softmax import ScoutNoDecoupleRouter, ZooterRouter
from scout.routing.routers.knn import KNNRouter
from scout.routing.routers.linear import LinearRouter
from scout.routing.routers.matrix_factorization import MatrixFactorizationRouter
from scout.routing.routers.mlp import MLPRouter
from scout.routing.routers.reference_points import AlwaysRouter, MeanRouter, OracleRouter
from scout.routing.routers.routerdc import RouterDCRouter
from scout.routing.routers.scout import ScoutRouter

ROUTERS: dict[str, type[Router]] = {cls.name: cls for cls in (
    ScoutRouter, ScoutNoDecoupleRouter, ZooterRouter, RouterDCRouter, MLPRouter, MatrixFactorizationRouter,
    KNNRouter, LinearRouter, MeanRouter, AlwaysRouter, OracleRouter)}


class UnknownRouterError(InvalidInputError):
    """No router is registered under the requested name."""


def router_class(name: str) -> type[Router]:
    """The class registered as ``name`` ("always:<model>" resolves to the always router)."""
    base = name.split(":", 1)[0]
    if base not in ROUTERS:
        raise UnknownRouterError(f"unknown router {name!r}; known: {sorted(ROUTERS)} (and 'always:<model>')")
    return ROUTERS[base]


def make_router(name: str, metric: str | None = None, profile: str | None = None, **overrides: Any) -> Router:
    """A new router with the paper's defaults for ``metric`` (see defaults.py), then ``overrides``.

    "always:<model>" makes the always router for that model name or column index.
    """
    cls = router_class(name)
    params = metric_defaults(cls.name, metric, profile)
    if ":" in name:
        if cls is not AlwaysRouter:
            raise UnknownRouterError(f"only 'always' takes a ':<model>' suffix, got {name!r}")
        params["model"] = name.split(":", 1)[1]
    params.update(overrides)
    return cls(**params)
