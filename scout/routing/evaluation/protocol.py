"""The per-seed evaluation protocol: split, fit a router, regret over the cost subspaces, deferral sweeps.

One call evaluates one router on one seed's object-disjoint split, exactly as the reference scripts
do (REFERENCE.md §9b): true utilities u = S (higher-better) or −S, the router's predicted utilities
on the test rows, the input-agnostic baseline (train+val column means) on the same split, the C0 / C
/ C_dep grids from test ∪ train+val percentiles, and the latency / memory / latency⊙memory sweeps
normalised on the test set. fit_split is the shared first half (split, scanner option, fit, predict) that
the experiments (evaluation/experiments/) build on. Fan-out over seeds and routers is the caller's (a flow).
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.base import Router, to_utility
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.deferral import (
    FAMILIES, DeferralCurve, deferral_curve, paper_family, sweep_family, utility_bounds,
    zero_router_aiq_routerbench,
)
from scout.routing.evaluation.grids import (
    SUBSPACES, CostGrid, build_grid, check_kinds, dependent_columns, invariant_columns,
)
from scout.routing.evaluation.regret import grid_regret
from scout.routing.evaluation.scanner_option import MEASURED_MODES, ScannerOption, apply_scanner, parse_scanner
from scout.routing.evaluation.splits import Split, SplitSpec, make_split, split_label

C0_ONLY_ROUTERS = frozenset({"zooter", "routerdc"})  # fallback when a router has no `cost_aware` flag
RouterFactory = Callable[..., Router]  # factory(name, **overrides), e.g. partial(make_router, metric="dcd")


@dataclass(frozen=True)
class SubspaceResult:
    """Mean regret over one subspace for the router, the input-agnostic baseline and each always-model."""

    subspace: str
    regret: float
    baseline_regret: float
    per_model: dict[str, float]
    grid_size: int


@dataclass(frozen=True)
class FamilyResult:
    """A router's deferral curve for one family, and the Zero router's AIQ on the same seed."""

    curve: DeferralCurve
    norm_lo: float
    norm_hi: float
    zero_router_aiq: float
    zero_router_aiq_routerbench: float


@dataclass(frozen=True)
class SeedResult:
    """Everything one (router, seed) evaluation produces; rows for the warehouse via the two *_rows methods."""

    router: str
    seed: int
    split: str
    model_names: tuple[str, ...]
    kinds: tuple[str, ...]
    n_train_val: int
    test_rows: np.ndarray
    subspaces: dict[str, SubspaceResult]
    families: dict[str, FamilyResult]
    c0_choice: np.ndarray
    c0_best: np.ndarray
    fit_seconds: float
    eval_seconds: float
    notes: tuple[str, ...] = field(default=())
    scanner: str = "none"  # the view-invariant option's label (scanner_option.py)
    settings: Mapping[str, Any] = field(default_factory=dict)  # the router's settings values

    def evaluation_rows(self) -> list[dict[str, Any]]:
        """Rows for the `evaluations` table, one per subspace and family (the caller adds run_id, dataset, metric)."""
        rows = [{"router": self.router, "seed": self.seed, "subspace": s.subspace, "regret": s.regret, "aiq": None,
                 "extras": {"baseline_regret": s.baseline_regret, "grid_size": s.grid_size, "scanner": self.scanner,
                            "per_model": {m: _json_float(v) for m, v in s.per_model.items()}}}
                for s in self.subspaces.values()]
        rows += [{"router": self.router, "seed": self.seed, "subspace": name, "regret": None,
                  "aiq": _json_float(f.curve.aiq),
                  "extras": {"aiq_trapezoid": _json_float(f.curve.aiq_trapezoid),
                             "aiq_routerbench": _json_float(f.curve.aiq_routerbench),
                             "zero_router_aiq": _json_float(f.zero_router_aiq),
                             "zero_router_aiq_routerbench": _json_float(f.zero_router_aiq_routerbench),
                             "norm_lo": f.norm_lo, "norm_hi": f.norm_hi, "scanner": self.scanner}}
                 for name, f in self.families.items()]
        return rows

    def curve_rows(self) -> list[dict[str, Any]]:
        """One row per family for the `evaluation_curves` table: mean cost and normalised utility per λ."""
        return [{"router": self.router, "seed": self.seed, "family": name,
                 "cost": f.curve.cost.tolist(), "utility": f.curve.utility.tolist()}
                for name, f in self.families.items()]


def _json_float(value: float) -> float | None:
    """A float for JSON (None for NaN or inf, which JSON cannot hold)."""
    return float(value) if math.isfinite(value) else None


def _check_inputs(X: np.ndarray, S: np.ndarray, objects: Sequence[str], categories: Sequence[str] | None,
                  model_names: Sequence[str]) -> None:
    """Reject inputs whose row counts or widths disagree, or whose scores are not finite."""
    if X.ndim != 2 or S.ndim != 2 or len(X) != len(S):
        raise InvalidInputError(f"features {X.shape} and scores {S.shape} must be n×d and n×k with the same n")
    if len(objects) != len(S) or (categories is not None and len(categories) != len(S)):
        raise InvalidInputError("objects and categories need one entry per score row")
    if len(model_names) != S.shape[1]:
        raise InvalidInputError(f"{len(model_names)} model names for {S.shape[1]} score columns")
    if not np.isfinite(S).all():
        raise InvalidInputError(f"scores contain NaN or inf at rows {np.flatnonzero(~np.isfinite(S).all(1))[:5]}; "
                                f"score failures with the metric's worst value")


def _predict(router: Router, X_test: np.ndarray, S_test: np.ndarray) -> np.ndarray:
    """Predicted test utilities; the oracle router is handed the true scores instead of features."""
    oracle = getattr(router, "predict_utilities_oracle", None)
    u_hat = oracle(S_test) if oracle is not None else router.predict_utilities(X_test)
    return np.asarray(u_hat, dtype=np.float64)


def _cost_aware(router: Router, router_name: str) -> bool:
    """Whether the router can take a cost vector at inference (ZOOTER and RouterDC cannot)."""
    return bool(getattr(router, "cost_aware", router_name not in C0_ONLY_ROUTERS))


def is_decoupled(router: object) -> bool:
    """Whether the router scores view-invariant columns apart from its learned part (so they can change freely);
    routers without the flag (test doubles) count as coupled."""
    return getattr(router, "couples_view_invariant", True) is False


def _make_router(router_factory: RouterFactory, router_name: str, option: ScannerOption,
                 has_invariant: bool) -> tuple[Router, tuple[str, ...]]:
    """A fresh router; a decoupled one gets the option's view-invariant estimator, a coupled one a note."""
    router = router_factory(router_name)
    if not has_invariant or option.mode not in MEASURED_MODES:
        return router, ()
    if not is_decoupled(router):
        return router, (f"{router_name} learns or ignores the view-invariant columns itself: scanner "
                        f"{option.label!r} changes decoupled routers only",)
    if option.estimator is not None:
        router = router_factory(router_name, view_invariant=option.estimator)
    return router, ()


@dataclass(frozen=True)
class SplitFit:
    """A router fitted on one seed's train+val rows and its predicted utilities of the test rows."""

    router: Router
    router_name: str
    seed: int
    split: Split
    split_label: str
    scanner: ScannerOption
    u: np.ndarray  # true utilities of every row (columns after the scanner option)
    u_hat: np.ndarray  # predicted utilities of the test rows
    kinds: tuple[str, ...]
    names: tuple[str, ...]
    fit_seconds: float
    notes: tuple[str, ...] = ()

    @property
    def cost_aware(self) -> bool:
        return _cost_aware(self.router, self.router_name)

    @property
    def u_test(self) -> np.ndarray:
        return self.u[self.split.test]

    @property
    def baseline(self) -> np.ndarray:
        """The input-agnostic router of the same split: train+val column means, on every test row."""
        return np.tile(self.u[self.split.train_val].mean(axis=0), (len(self.split.test), 1))

    @property
    def u_all(self) -> np.ndarray:
        """test ∪ train+val utilities, the reference's rows for the cost percentiles."""
        return np.concatenate([self.u_test, self.u[self.split.train_val]])

    def grid(self, subspace: str) -> CostGrid:
        return build_grid(subspace, self.u_all, self.kinds)

    def subspace(self, name: str) -> SubspaceResult:
        """Router and input-agnostic regret over one subspace."""
        grid = self.grid(name)
        r, b = grid_regret(self.u_test, self.u_hat, grid), grid_regret(self.u_test, self.baseline, grid)
        return SubspaceResult(name, r.router, b.router,
                              {self.names[c]: float(v) for c, v in zip(grid.columns, r.per_model)}, grid.size)


def fit_split(X: np.ndarray, S: np.ndarray, objects: Sequence[str], categories: Sequence[str] | None,
              kinds: Sequence[object], higher_is_better: bool, router_factory: RouterFactory, router_name: str,
              seed: int, split: SplitSpec = "reference", scanner: str | float | ScannerOption | None = None,
              model_names: Sequence[str] | None = None, datasets: Sequence[str] | None = None) -> SplitFit:
    """Split by `seed`, apply the scanner option, fit `router_name` on train+val and predict the test rows.

    With scanner 'measured', a decoupled router's view-invariant predictions are the test rows' measured
    utilities; with 'ridge' / 'knn' / 'mean' it estimates them with that estimator (scanner_option.py).
    """
    X, S = np.asarray(X), np.asarray(S, dtype=np.float64)
    names = tuple(model_names) if model_names is not None else tuple(f"m{j}" for j in range(S.shape[1]))
    objects = np.asarray(objects)
    cats = None if categories is None else np.asarray(categories)
    _check_inputs(X, S, objects, cats, names)
    option = parse_scanner(scanner)
    S, kinds_t, names = apply_scanner(option, S, kinds, names, higher_is_better)
    kinds_t = check_kinds(kinds_t, S.shape[1])
    sp = make_split(split, objects, seed, datasets)
    tv, te = sp.train_val, sp.test
    start = time.perf_counter()
    router, notes = _make_router(router_factory, router_name, option, bool(invariant_columns(kinds_t)))
    named = {"names": names} if "names" in inspect.signature(router.fit).parameters else {}
    router = router.fit(X[tv], S[tv], objects[tv], None if cats is None else cats[tv], kinds_t, higher_is_better,
                        seed, **named)
    u_hat = _predict(router, X[te], S[te])
    if u_hat.shape != (len(te), S.shape[1]):
        raise InvalidInputError(f"router {router_name!r} predicted {u_hat.shape} utilities for {len(te)} test rows "
                                f"× {S.shape[1]} columns")
    u = to_utility(S, higher_is_better)
    if option.mode == "measured" and is_decoupled(router):
        inv = list(invariant_columns(kinds_t))
        u_hat[:, inv] = u[te][:, inv]  # the oracle view of each scanner: the test object's measured score
    return SplitFit(router, router_name, int(seed), sp, split_label(split), option, u, u_hat, kinds_t, names,
                    time.perf_counter() - start, notes)


def fit_on(data: RoutingData, router_factory: RouterFactory, router_name: str, seed: int,
           split: SplitSpec = "reference", scanner: str | float | ScannerOption | None = None) -> SplitFit:
    """fit_split on a RoutingData."""
    return fit_split(**data.protocol_args(), router_factory=router_factory, router_name=router_name, seed=seed,
                     split=split, scanner=scanner)


def _family_results(fit: SplitFit, families: Sequence[str],
                    costs: Mapping[str, Sequence[float]] | None) -> dict[str, FamilyResult]:
    """Deferral curve of the router per family, and the Zero router (input-agnostic sweep, trapezoid)."""
    results = {}
    u_te, baseline = fit.u_test, fit.baseline
    for name in families:
        fam = paper_family(name, fit.kinds, (costs or {}).get(name))
        lo, hi = utility_bounds(u_te, fit.kinds, fam)
        curve = deferral_curve(name, sweep_family(u_te, fit.u_hat, fam), lo, hi)
        zero = deferral_curve(name, sweep_family(u_te, baseline, fam), lo, hi)
        results[name] = FamilyResult(curve, lo, hi, zero.aiq_trapezoid, zero_router_aiq_routerbench(zero))
    return results


def evaluate_seed(X: np.ndarray, S: np.ndarray, objects: Sequence[str], categories: Sequence[str] | None,
                  kinds: Sequence[object], higher_is_better: bool, router_factory: RouterFactory,
                  router_name: str, seed: int, split: SplitSpec = "reference",
                  subspaces: Sequence[str] = SUBSPACES, families: Sequence[str] = FAMILIES,
                  scanner: str | float | ScannerOption | None = None,
                  costs: Mapping[str, Sequence[float]] | None = None,
                  model_names: Sequence[str] | None = None, datasets: Sequence[str] | None = None) -> SeedResult:
    """Fit `router_name` on seed `seed`'s train+val objects and evaluate it on its test objects.

    `scanner` is the view-invariant option (scanner_option.py); `costs` overrides a family's cost vector by
    name; `split` is a split name or a CrossDatasetSplit (then `datasets` labels each row); routers that take
    no cost (ZOOTER, RouterDC) are evaluated on c0 only.
    """
    fit = fit_split(X, S, objects, categories, kinds, higher_is_better, router_factory, router_name, seed, split,
                    scanner, model_names, datasets)
    start = time.perf_counter()
    notes = fit.notes
    if not fit.cost_aware:
        dropped = [s for s in subspaces if s != "c0"] + list(families)
        if dropped:
            notes += (f"{router_name} takes no cost at inference: only c0 evaluated (skipped {dropped})",)
        subspaces, families = [s for s in subspaces if s == "c0"], []
    results = {name: fit.subspace(name) for name in subspaces}
    fam_results = _family_results(fit, families, costs)
    dep = np.asarray(dependent_columns(fit.kinds))
    return SeedResult(router_name, fit.seed, fit.split_label, fit.names, fit.kinds, len(fit.split.train_val),
                      fit.split.test, results, fam_results, dep[np.argmax(fit.u_hat[:, dep], axis=1)],
                      dep[np.argmax(fit.u_test[:, dep], axis=1)], fit.fit_seconds, time.perf_counter() - start,
                      notes, fit.scanner.label, getattr(fit.router, "params", {}))


def evaluate_routers(X: np.ndarray, S: np.ndarray, objects: Sequence[str], categories: Sequence[str] | None,
                     kinds: Sequence[object], higher_is_better: bool, router_factory: RouterFactory,
                     routers: Sequence[str], seeds: Iterable[int], **options: Any) -> list[SeedResult]:
    """evaluate_seed for every seed and router (seed-major), with the same options."""
    return [evaluate_seed(X, S, objects, categories, kinds, higher_is_better, router_factory, name, seed, **options)
            for seed in seeds for name in routers]
