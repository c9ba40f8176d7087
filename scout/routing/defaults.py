"""Per-metric hyper-parameters of the softmax routers (paper Table 6; REFERENCE.md §9b ``utils/config.py``).

Only the temperature T and the smoothing weight beta change with the metric; every other
hyper-parameter is the router's class default. DCD has two settings: the GSO one (T = 1.0,
beta = 0.7) and the BigBIRD + YCB one (T = 0.5, beta = 0.5), chosen with ``profile``. The other
metrics were tuned on BigBIRD + YCB only. A metric not listed here gets the class defaults
(T = 1.0, beta = 0.7, the reference scripts' argparse defaults): pass T and beta explicitly for it.
"""

from __future__ import annotations

from typing import Any

from scout.errors import InvalidInputError

SOFTMAX_ROUTERS = frozenset({"scout", "scout-nodc", "zooter"})
PROFILES = ("gso", "ycb")

# metric -> (T, beta); "dcd" is resolved through the profile.
_METRIC_T_BETA: dict[str, tuple[float, float]] = {
    "cd_l2": (0.1, 0.5),
    "cd_l1": (0.2, 0.5),
    "iou": (2.0, 0.5),
    "emd": (0.15, 0.5),
    "eval3d_geo_gt": (0.1, 0.5),
    "eval3d_struct_gt": (0.2, 0.5),
}
_DCD_T_BETA = {"gso": (1.0, 0.7), "ycb": (0.5, 0.5)}

KNOWN_METRICS = ("dcd", *_METRIC_T_BETA)


def metric_defaults(router: str, metric: str | None, profile: str | None = None) -> dict[str, Any]:
    """The metric-specific hyper-parameters of ``router`` ({} for routers that have none)."""
    if profile is not None and profile not in PROFILES:
        raise InvalidInputError(f"profile must be one of {PROFILES}, got {profile!r}")
    if router not in SOFTMAX_ROUTERS or metric is None:
        return {}
    if metric == "dcd":
        T, beta = _DCD_T_BETA[profile or "gso"]
    elif metric in _METRIC_T_BETA:
        T, beta = _METRIC_T_BETA[metric]
    else:
        return {}
    return {"T": T, "beta": beta}
