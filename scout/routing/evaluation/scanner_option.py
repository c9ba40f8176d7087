"""The evaluation's view-invariant option (``--scanner``): which score the scanner columns get, parsed in one place.

- ``none``: the data as it is (measured scanner columns, if any, scored by each router's own setting);
- ``perfect`` / a number: append one fixed-score scanner column (the paper's pass: 0 for distances,
  1 for higher-better metrics), for data without scanner columns;
- ``measured``: the data's scanner columns, and a decoupled router's estimate of them replaced by each
  test object's measured score (the oracle view of a scanner);
- ``ridge`` / ``knn`` / ``mean``: the data's scanner columns, estimated per object from image features by
  view_invariant.py's estimators fitted on the training objects (the paper's future work).
Coupled routers (scout-nodc, zooter, routerdc, always, oracle) learn or ignore those columns themselves,
so the last two options change only decoupled routers; the protocol notes that on the result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import VIEW_INVARIANT
from scout.routing.evaluation.grids import invariant_columns, kind_names
from scout.routing.view_invariant import perfect_score

FIXED_MODES = ("perfect", "fixed")
MEASURED_MODES = ("measured", "ridge", "knn", "mean")
ESTIMATORS = ("ridge", "knn", "mean")
SCANNER_MODES = ("none", *FIXED_MODES, *MEASURED_MODES)
SCANNER_COLUMN = "scanner"


@dataclass(frozen=True)
class ScannerOption:
    """A parsed --scanner choice: ``mode`` (SCANNER_MODES) and, for ``fixed``, the raw score."""

    mode: str = "none"
    value: float | None = None

    @property
    def label(self) -> str:
        """How results record the choice: the mode, or the fixed raw score as ``fixed:<value>``."""
        return f"fixed:{self.value:g}" if self.mode == "fixed" else self.mode

    @property
    def estimator(self) -> str | None:
        """The view_invariant setting a decoupled router gets for this option (None: its own)."""
        return self.mode if self.mode in ESTIMATORS else None


def parse_scanner(spec: str | float | ScannerOption | None) -> ScannerOption:
    """measured | ridge | knn | mean | perfect | <raw score> | fixed:<raw score> | none (or None)."""
    if isinstance(spec, ScannerOption):
        return spec
    if spec is None:
        return ScannerOption()
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        value = float(spec)
    else:
        text = str(spec).strip().lower()
        if text in ("none", "perfect", *MEASURED_MODES):
            return ScannerOption(text)
        try:
            value = float(text.removeprefix("fixed:"))
        except ValueError:
            raise InvalidInputError(f"unknown scanner option {spec!r}; use measured, ridge, knn, mean, perfect, "
                                    "a raw score (e.g. 0.05) or none") from None
    if not math.isfinite(value):
        raise InvalidInputError(f"a fixed scanner score must be finite, got {spec!r}")
    return ScannerOption("fixed", value)


def default_scanner(kinds: Sequence[object]) -> str:
    """The protocol's default, as the release runs it: the perfect scanner for data without measured scanner
    columns (C and the latency family need one), else the data as it is."""
    return "none" if invariant_columns(kinds) else "perfect"


def apply_scanner(option: ScannerOption, S: np.ndarray, kinds: Sequence[object], names: Sequence[str],
                  higher_is_better: bool) -> tuple[np.ndarray, tuple[str, ...], tuple[str, ...]]:
    """The score matrix the option evaluates on: a fixed column appended (perfect / fixed), or the data checked
    to hold the measured scanner columns the other options need."""
    kinds_t, names_t = kind_names(kinds), tuple(names)
    measured = invariant_columns(kinds_t)
    if option.mode in FIXED_MODES:
        if measured:
            raise InvalidInputError(
                f"the data already has measured view-invariant columns {[names_t[j] for j in measured]}; use "
                f"--scanner measured|ridge|knn|mean for them, or drop them to evaluate a fixed-score scanner")
        value = perfect_score(higher_is_better) if option.mode == "perfect" else float(option.value)
        return (np.hstack([S, np.full((len(S), 1), value)]), kinds_t + (VIEW_INVARIANT,),
                names_t + (SCANNER_COLUMN,))
    if option.mode in MEASURED_MODES and not measured:
        raise InvalidInputError(f"--scanner {option.mode} needs measured scanner scores (view-invariant columns) in "
                                "the data, and this data has none; score a view-invariant model (`scout reconstruct`"
                                " and `scout score`) or use --scanner perfect|<value>|none")
    return S, kinds_t, names_t
