"""Cost subspaces of the SCOUT protocol (C0, C, C ∩ c_inv = ∞) as per-column grids of cost values.

A grid lists, for each participating column, the values its cost takes; the subspace is the product
of these lists. Columns outside `columns` cost +inf (never chosen). Built exactly as the reference
code (scout-model-routing/scout utils/evaluations.py `_build_percentile_cost_ranges`), REFERENCE.md §9b.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import VIEW_INVARIANT, VIEWPOINT_DEPENDENT

SUBSPACES = ("c0", "c", "c_dep")


@dataclass(frozen=True)
class CostGrid:
    """A product grid of cost vectors: column `columns[i]` takes every value of `values[i]`."""

    name: str
    columns: tuple[int, ...]
    values: tuple[np.ndarray, ...]

    @property
    def size(self) -> int:
        """Number of cost vectors in the product."""
        return math.prod(len(v) for v in self.values)  # Python ints: many-column grids exceed int64


def _kind_value(kind: object) -> str:
    """The kind as its plain string (accepts str-valued enums such as ModelKind)."""
    return str(getattr(kind, "value", kind))


def kind_names(kinds: Sequence[object]) -> tuple[str, ...]:
    """The kinds as plain strings."""
    return tuple(_kind_value(k) for k in kinds)


def check_kinds(kinds: Sequence[object], n_columns: int) -> tuple[str, ...]:
    """Validate one kind per score column and return them as plain strings."""
    values = kind_names(kinds)
    if len(values) != n_columns:
        raise InvalidInputError(f"kinds lists {len(values)} entries but the score matrix has {n_columns} "
                                f"columns; give one kind per model column")
    unknown = sorted(set(values) - {VIEWPOINT_DEPENDENT, VIEW_INVARIANT})
    if unknown:
        raise InvalidInputError(f"unknown model kinds {unknown}; use {VIEWPOINT_DEPENDENT!r} or {VIEW_INVARIANT!r}")
    if VIEWPOINT_DEPENDENT not in values:
        raise InvalidInputError("no viewpoint-dependent column: the protocol routes between image-to-3D models")
    return values


def dependent_columns(kinds: Sequence[object]) -> tuple[int, ...]:
    """Indices of the viewpoint-dependent columns, in column order."""
    return tuple(i for i, k in enumerate(kinds) if _kind_value(k) == VIEWPOINT_DEPENDENT)


def invariant_columns(kinds: Sequence[object]) -> tuple[int, ...]:
    """Indices of the view-invariant columns (scanners), in column order."""
    return tuple(i for i, k in enumerate(kinds) if _kind_value(k) == VIEW_INVARIANT)


def percentile_cost_ranges(u_all: np.ndarray, spread_columns: Sequence[int], n_points: int,
                           spread_scale: float) -> list[np.ndarray]:
    """Per column: linspace(P75_j − spread_scale·min_spread, P75_j, n_points), min over `spread_columns`.

    Same expression order as the reference so the grid values are bit-identical.
    """
    lo = np.percentile(u_all, 25, axis=0)
    hi = np.percentile(u_all, 75, axis=0)
    spread = hi - lo
    min_spread = np.min(spread[list(spread_columns)], axis=0)
    return [np.linspace(hi[i] - min_spread * spread_scale, hi[i], n_points) for i in range(u_all.shape[1])]


def grid_c0(kinds: Sequence[object]) -> CostGrid:
    """C0: c_dep = 0 and c_inv = +inf (choose among viewpoint-dependent models only)."""
    dep = dependent_columns(kinds)
    return CostGrid("c0", dep, tuple(np.zeros(1) for _ in dep))


def grid_c(u_all: np.ndarray, kinds: Sequence[object]) -> CostGrid:
    """C: every column (scanners included), 10 points, spread 11/10, min spread over dependent columns.

    The reference drops the last (pass) column from the min spread (`exclude_last=1`); with the
    paper's layout (4 models + pass) that is exactly the viewpoint-dependent columns.
    """
    if not invariant_columns(kinds):
        raise InvalidInputError("subspace 'c' needs a view-invariant column; pass scanner='perfect' "
                                "(the paper's setting) or a scanner score")
    ranges = percentile_cost_ranges(u_all, dependent_columns(kinds), n_points=10, spread_scale=11 / 10)
    return CostGrid("c", tuple(range(u_all.shape[1])), tuple(ranges))


def grid_c_dep(u_all: np.ndarray, kinds: Sequence[object]) -> CostGrid:
    """C ∩ c_inv = ∞: dependent columns only, 20 points, spread 21/20.

    Reference quirk, kept on purpose: `exclude_last=1` on the 4-model matrix drops the LAST dependent
    column (TripoSR) from the min spread, so min_spread is over the other dependent columns.
    """
    dep = dependent_columns(kinds)
    if len(dep) < 2:
        raise InvalidInputError("subspace 'c_dep' needs at least two viewpoint-dependent columns")
    u_dep = u_all[:, list(dep)]
    ranges = percentile_cost_ranges(u_dep, range(len(dep) - 1), n_points=20, spread_scale=21 / 20)
    return CostGrid("c_dep", dep, tuple(ranges))


def build_grid(name: str, u_all: np.ndarray, kinds: Sequence[object]) -> CostGrid:
    """The named subspace grid; `u_all` holds true utilities of test ∪ train+val (all columns)."""
    if name == "c0":
        return grid_c0(kinds)
    if name == "c":
        return grid_c(u_all, kinds)
    if name == "c_dep":
        return grid_c_dep(u_all, kinds)
    raise InvalidInputError(f"unknown cost subspace {name!r}; use one of {SUBSPACES}")
