"""Per-metric settings of the softmax routers and the paper's named profiles (paper Table 6; REFERENCE.md §9b
``utils/config.py``).

Only the temperature T and the smoothing weight beta change with the metric; every other setting is
the router's declared default (ridge alpha 1e3, kNN k 40, LR alpha 1e4 throughout the paper). Without a
profile, DCD gets the GSO values (T = 1.0, beta = 0.7) and the other metrics their BigBIRD + YCB values.
Profiles: ``paper-gso`` (DCD on GSO), ``paper-ycb-<metric>`` (BigBIRD + YCB, one per metric) and
``paper-ycb`` (the latter for the run's metric); ``gso`` and ``ycb`` are their short names.
"""

from __future__ import annotations

from typing import Any

from scout.errors import InvalidInputError

SOFTMAX_ROUTERS = frozenset({"scout", "scout-nodc", "zooter"})

_GSO_T_BETA = (1.0, 0.7)
# BigBIRD + YCB: metric -> (T, beta), the appendix's temperature table with beta = 0.5.
_YCB_T_BETA: dict[str, tuple[float, float]] = {
    "dcd": (0.5, 0.5),
    "cd_l2": (0.1, 0.5),
    "cd_l1": (0.2, 0.5),
    "iou": (2.0, 0.5),
    "emd": (0.15, 0.5),
    "eval3d_geo_gt": (0.1, 0.5),
    "eval3d_struct_gt": (0.2, 0.5),
}
KNOWN_METRICS = tuple(_YCB_T_BETA)
_ALIASES = {"gso": "paper-gso", "ycb": "paper-ycb"}
PROFILES = ("paper-gso", "paper-ycb", *(f"paper-ycb-{m}" for m in KNOWN_METRICS), *_ALIASES)


class UnknownProfileError(InvalidInputError):
    """A profile name that does not exist, or one tuned for another metric than the run's."""


def _profile_t_beta(profile: str, metric: str | None) -> tuple[float, float]:
    """(T, beta) of a named profile for ``metric``; a profile tuned for another metric is refused."""
    name = _ALIASES.get(profile, profile)
    if name == "paper-gso":
        if metric not in (None, "dcd"):
            raise UnknownProfileError(f"profile {profile!r} is the paper's GSO setting, tuned for dcd only; the run's "
                                      f"metric is {metric!r}: use paper-ycb-{metric} or set scout.T / scout.beta")
        return _GSO_T_BETA
    if name == "paper-ycb":
        if metric not in _YCB_T_BETA:
            raise UnknownProfileError(f"profile {profile!r} picks T and beta by metric, and metric {metric!r} has "
                                      f"none; known metrics: {list(KNOWN_METRICS)}")
        return _YCB_T_BETA[metric]
    tuned = name.removeprefix("paper-ycb-")
    if name.startswith("paper-ycb-") and tuned in _YCB_T_BETA:
        if metric is not None and metric != tuned:
            raise UnknownProfileError(f"profile {profile!r} is tuned for metric {tuned!r}, but the run's metric is "
                                      f"{metric!r}; use paper-ycb-{metric} or set scout.T / scout.beta explicitly")
        return _YCB_T_BETA[tuned]
    raise UnknownProfileError(f"unknown profile {profile!r}; profiles: {list(PROFILES)}")


def metric_defaults(router: str, metric: str | None, profile: str | None = None) -> dict[str, Any]:
    """The metric- or profile-specific settings of ``router`` ({} for routers that have none)."""
    if profile is not None:
        t_beta = _profile_t_beta(profile, metric)
    elif metric == "dcd":
        t_beta = _GSO_T_BETA
    elif metric in _YCB_T_BETA:
        t_beta = _YCB_T_BETA[metric]
    else:
        return {}
    if router not in SOFTMAX_ROUTERS:
        return {}
    return {"T": t_beta[0], "beta": t_beta[1]}
