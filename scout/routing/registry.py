"""Routers by name: one dict of ``"module:Class"`` strings, one factory (``make_router``), as RouteLLM's controller.

A router's module is imported only when that router is asked for, so loading a kNN, linear or mean
artifact never imports torch (only the neural routers' modules do).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from scout.errors import InvalidInputError
from scout.routing.base import Router
from scout.routing.defaults import metric_defaults
from scout.routing.settings import Setting, validate_overrides

ROUTERS: dict[str, str] = {
    "scout": "scout.routing.routers.scout:ScoutRouter",
    "scout-nodc": "scout.routing.routers.coupled_softmax:ScoutNoDecoupleRouter",
    "zooter": "scout.routing.routers.coupled_softmax:ZooterRouter",
    "routerdc": "scout.routing.routers.routerdc:RouterDCRouter",
    "mlp": "scout.routing.routers.mlp:MLPRouter",
    "mf": "scout.routing.routers.matrix_factorization:MatrixFactorizationRouter",
    "knn": "scout.routing.routers.knn:KNNRouter",
    "lr": "scout.routing.routers.linear:LinearRouter",
    "mean": "scout.routing.routers.reference_points:MeanRouter",
    "always": "scout.routing.routers.reference_points:AlwaysRouter",
    "oracle": "scout.routing.routers.reference_points:OracleRouter",
}


class UnknownRouterError(InvalidInputError):
    """No router is registered under the requested name."""


def check_router_name(name: str) -> str:
    """The registry key of ``name`` ("always:<model>" is the always router); raises for an unknown router. Imports
    nothing, so the CLI checks router names without loading torch."""
    base = name.split(":", 1)[0]
    if base not in ROUTERS:
        raise UnknownRouterError(f"unknown router {name!r}; known: {sorted(ROUTERS)} (and 'always:<model>')")
    return base


def router_class(name: str) -> type[Router]:
    """The class registered as ``name`` ("always:<model>" resolves to the always router), imported on demand."""
    module, _, class_name = ROUTERS[check_router_name(name)].partition(":")
    return getattr(importlib.import_module(module), class_name)


def make_router(name: str, metric: str | None = None, profile: str | None = None, **overrides: Any) -> Router:
    """A new router with the paper's settings for ``metric`` or ``profile`` (defaults.py), then ``overrides``.

    "always:<model>" makes the always router for that model name or column index. Every value is
    checked against the router's declared settings; the router records where they came from (``origin``).
    """
    cls = router_class(name)
    params = metric_defaults(cls.name, metric, profile)
    if ":" in name:
        if cls.name != "always":
            raise UnknownRouterError(f"only 'always' takes a ':<model>' suffix, got {name!r}")
        params["model"] = name.split(":", 1)[1]
    params.update(overrides)
    router = cls(**params)
    router.origin = {"metric": metric, "profile": profile,
                     "overrides": {key: router.params[key] for key in overrides}}
    return router


def router_settings(name: str) -> tuple[Setting, ...]:
    """The declared settings of router ``name`` (with its view-invariant scorer when it is decoupled)."""
    return router_class(name).declared_settings()


def check_overrides(overrides: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """{"scout.beta": 0.5, "knn.k": "20"} -> {"scout": {"beta": 0.5}, "knn": {"k": 20}}, or a clear error."""
    return validate_overrides(overrides or {}, router_settings, tuple(ROUTERS))


@dataclass(frozen=True)
class RouterSettings:
    """How a run makes its routers: metric defaults or a profile, then checked ``<router>.<setting>`` overrides.

    Calling it is a router factory, ``settings(name, **extra)`` (the protocol's RouterFactory); it pickles,
    so a flow can hand it to its tasks.
    """

    metric: str | None = None
    profile: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        metric_defaults("scout", self.metric, self.profile)  # an unknown or mismatched profile fails here
        object.__setattr__(self, "overrides", dict(self.overrides))
        object.__setattr__(self, "_by_router", check_overrides(self.overrides))

    def __call__(self, name: str, **extra: Any) -> Router:
        own = self._by_router.get(name.split(":", 1)[0], {})  # type: ignore[attr-defined]
        return make_router(name, self.metric, self.profile, **{**own, **extra})

    def values(self, name: str) -> dict[str, Any]:
        """Every setting router ``name`` gets in this run."""
        return self(name).params

    def record(self, routers: Sequence[str]) -> dict[str, Any]:
        """What a run row stores: metric, profile, the overrides as given, and each router's full settings."""
        return {"metric": self.metric, "profile": self.profile, "overrides": dict(self.overrides),
                "routers": {name: self.values(name) for name in routers}}
