"""Routing: routers (SCOUT and baselines), cost vectors, artifacts, the robot runtime and the evaluation protocol.

``scout.routing.load(path)`` returns a RouterRuntime; it is imported on first use, so importing the
evaluation modules of this package does not load torch.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Decision", "RouterRuntime", "load"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from scout.routing import runtime

        return getattr(runtime, name)
    raise AttributeError(f"module 'scout.routing' has no attribute {name!r}")
