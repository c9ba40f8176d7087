"""Router settings: what each router declares (name, type, range or choices, default) and how overrides are checked.

A router lists its settings as a class attribute (``Router.settings``); ``check_value`` turns a Python
value or a command-line string ("0.5", "true", "none", "1e-8,1e8") into the declared type or names the
allowed range. ``validate_overrides`` checks prefixed overrides such as ``{"scout.beta": 0.5}`` for a
whole run. Profiles (defaults.py) and per-metric defaults go through the same checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scout.errors import InvalidInputError
from scout.routing.view_invariant import make_view_invariant_scorer

KINDS = ("float", "int", "bool", "choice", "text", "pair", "scorer")
_TRUE, _FALSE, _NONE = {"true", "yes", "1", "on"}, {"false", "no", "0", "off"}, {"none", "null"}


class UnknownSettingError(InvalidInputError):
    """An override names a router or a setting that does not exist."""


class SettingValueError(InvalidInputError):
    """An override's value has the wrong type or lies outside the setting's range."""


@dataclass(frozen=True)
class Setting:
    """One tunable of a router: its type (KINDS), default, inclusive range [low, high] (open ends by flags) or choices."""

    name: str
    kind: str
    default: Any
    doc: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    optional: bool = False  # None is allowed (e.g. init_seed: None = use the fit seed)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"setting {self.name!r}: kind {self.kind!r} is not one of {KINDS}")

    def describe(self) -> str:
        """One line: name, type, range or choices, default (for error messages and listings)."""
        if self.choices:
            allowed = "one of " + "|".join(self.choices)
        elif self.low is not None or self.high is not None:
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            allowed = f"{'(' if self.low_open or self.low is None else '['}{lo}, {hi}" \
                      f"{')' if self.high_open or self.high is None else ']'}"
        else:
            allowed = {"scorer": "mean|perfect|ridge|knn|fixed:<value>|<number>", "pair": "low,high",
                       "bool": "true|false"}.get(self.kind, "any")
        return f"{self.name} ({self.kind}{', or none' if self.optional else ''}; {allowed}; default {self.default!r})"


def float_setting(name: str, default: float, doc: str = "", low: float | None = None, high: float | None = None,
                  low_open: bool = False, high_open: bool = False) -> Setting:
    return Setting(name, "float", default, doc, low, high, low_open, high_open)


def int_setting(name: str, default: int | None, doc: str = "", low: int | None = None, high: int | None = None,
                optional: bool = False) -> Setting:
    return Setting(name, "int", default, doc, low, high, optional=optional)


def bool_setting(name: str, default: bool, doc: str = "") -> Setting:
    return Setting(name, "bool", default, doc)


def choice_setting(name: str, default: str, choices: Sequence[str], doc: str = "") -> Setting:
    return Setting(name, "choice", default, doc, choices=tuple(choices))


def network_settings(lr: float, epochs: int, dropout: bool = True) -> tuple[Setting, ...]:
    """The settings of the small torch MLPs trained by learners/networks.py (Adam, mini-batches)."""
    out = (
        float_setting("lr", lr, "Adam learning rate", low=0, low_open=True),
        float_setting("weight_decay", 1e-4, "Adam weight decay", low=0),
        int_setting("batch_size", 128, "mini-batch size", low=1),
        int_setting("epochs", epochs, "passes over the training rows", low=1),
    )
    if dropout:
        out += (
            int_setting("hidden", 128, "units in each of the two hidden layers", low=1),
            float_setting("dropout", 0.2, "dropout probability", low=0, high=1, high_open=True),
            bool_setting("dropout_all_epochs", False,
                         "keep dropout on after the first epoch (the reference switches it off)"),
        )
    return out + (int_setting("init_seed", None, "fixed network seed (none: the fit seed)", low=0, optional=True),)


def softmax_settings(epochs: int) -> tuple[Setting, ...]:
    """T, beta and smoothing of the tag-smoothed softmax routers (scout, scout-nodc, zooter), plus their MLP."""
    return (
        float_setting("T", 1.0, "softmax temperature of the labels", low=0, low_open=True),
        float_setting("beta", 0.7, "tag smoothing weight of the image's own score (1 = no smoothing)", low=0, high=1),
        bool_setting("smoothing", True, "apply tag smoothing at all"),
    ) + network_settings(1e-4, epochs)


def _bad(setting: Setting, value: Any, where: str, why: str) -> SettingValueError:
    return SettingValueError(f"{where}{setting.name} = {value!r}: {why}; expected {setting.describe()}")


def _number(setting: Setting, value: Any, where: str) -> float:
    if isinstance(value, bool):
        raise _bad(setting, value, where, "a boolean is not a number")
    try:
        number = float(value.strip()) if isinstance(value, str) else float(value)
    except (TypeError, ValueError):
        raise _bad(setting, value, where, "not a number") from None
    if math.isnan(number):
        raise _bad(setting, value, where, "NaN is not a value")
    return number


def _in_range(setting: Setting, number: float, value: Any, where: str) -> None:
    lo, hi = setting.low, setting.high
    if (lo is not None and (number < lo or (setting.low_open and number == lo))) or \
            (hi is not None and (number > hi or (setting.high_open and number == hi))):
        raise _bad(setting, value, where, "out of range")


def _convert(setting: Setting, value: Any, where: str) -> Any:
    kind = setting.kind
    if kind in ("float", "int"):
        number = _number(setting, value, where)
        if kind == "int":
            if not number.is_integer():
                raise _bad(setting, value, where, "not a whole number")
            number = int(number)
        elif not math.isfinite(number):
            raise _bad(setting, value, where, "not finite")
        _in_range(setting, number, value, where)
        return number
    if kind == "bool":
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in _TRUE | _FALSE:
            return text in _TRUE
        raise _bad(setting, value, where, "not a boolean (true/false)")
    if kind == "choice":
        if str(value) not in setting.choices:
            raise _bad(setting, value, where, "not an allowed choice")
        return str(value)
    if kind == "pair":
        parts = value.split(",") if isinstance(value, str) else list(value) if isinstance(value, Sequence) else None
        if parts is None or len(parts) != 2:
            raise _bad(setting, value, where, "needs two numbers, low and high")
        low, high = (_number(setting, p, where) for p in parts)
        if not (0 < low < high < math.inf):
            raise _bad(setting, value, where, "needs 0 < low < high < inf")
        return [low, high]
    if kind == "scorer":
        spec = value if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
        try:
            make_view_invariant_scorer(spec, higher_is_better=False)
        except InvalidInputError as exc:
            raise _bad(setting, value, where, str(exc)) from None
        return spec
    return value if isinstance(value, (int, str)) else str(value)  # text


def check_value(setting: Setting, value: Any, where: str = "") -> Any:
    """``value`` as the setting's type (strings from a command line are parsed), or SettingValueError."""
    if value is None or (isinstance(value, str) and value.strip().lower() in _NONE and setting.kind != "choice"):
        if setting.optional or setting.default is None:
            return None
        raise _bad(setting, value, where, "none is not allowed")
    return _convert(setting, value, where)


def check_params(router: str, settings: Sequence[Setting], params: Mapping[str, Any]) -> dict[str, Any]:
    """Every declared setting: its default, or the checked value of ``params``; unknown names are refused."""
    declared = {s.name: s for s in settings}
    unknown = sorted(set(params) - set(declared))
    if unknown:
        raise UnknownSettingError(f"router {router!r} has no settings {unknown}; its settings are: "
                                  + "; ".join(s.describe() for s in settings))
    return {name: check_value(s, params[name], f"{router}.") if name in params else s.default
            for name, s in declared.items()}


def split_key(key: str, known_routers: Sequence[str]) -> tuple[str, str]:
    """("scout", "beta") from "scout.beta"; the router part must be a known router."""
    router, dot, name = str(key).rpartition(".")
    if not dot or not router or not name:
        raise UnknownSettingError(f"setting {key!r} must be written <router>.<setting>, e.g. scout.beta=0.5")
    if router not in known_routers:
        raise UnknownSettingError(f"setting {key!r} names router {router!r}, which does not exist; routers: "
                                  f"{sorted(known_routers)}")
    return router, name


def validate_overrides(overrides: Mapping[str, Any], settings_of: Callable[[str], Sequence[Setting]],
                       known_routers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """{"scout.beta": "0.5", ...} -> {"scout": {"beta": 0.5}, ...}, every key and value checked."""
    out: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        router, name = split_key(key, known_routers)
        declared = {s.name: s for s in settings_of(router)}
        if name not in declared:
            raise UnknownSettingError(f"unknown setting {key!r}: router {router!r} has " +
                                      "; ".join(s.describe() for s in declared.values()))
        out.setdefault(router, {})[name] = check_value(declared[name], value, f"{router}.")
    return out


def parse_assignments(items: Sequence[str]) -> dict[str, str]:
    """["scout.beta=0.5", "scout.T=0.5"] (the CLI's --set) -> {"scout.beta": "0.5", "scout.T": "0.5"}."""
    out: dict[str, str] = {}
    for item in items:
        key, eq, value = str(item).partition("=")
        if not eq or not key.strip():
            raise UnknownSettingError(f"--set {item!r} must be <router>.<setting>=<value>, e.g. scout.beta=0.5")
        if key.strip() in out:
            raise UnknownSettingError(f"--set gives {key.strip()!r} twice; give each setting once")
        out[key.strip()] = value.strip()
    return out
