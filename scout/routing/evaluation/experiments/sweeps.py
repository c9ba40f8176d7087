"""One-at-a-time setting sweeps (paper appendix "Ablations"): one setting varied, the others as the run sets them.

The paper sweeps SCOUT's beta, T, learning rate and epochs on C0, z-hat's ridge alpha on C, the same four
for SCOUT without decoupling, kNN's k and LR's alpha, on seeds 0–49 (hyper-parameters were chosen there;
final results use 50–199). The value grids below are ours (the paper prints only the curves); each
contains the paper's chosen value. A C0-only sweep of a p-hat setting fits SCOUT with z_mode 'equal':
C0 regret does not depend on z-hat (it shifts every viewpoint-dependent utility alike), so this skips
the five CV networks and changes no choice.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.summary import regret_summary
from scout.routing.evaluation.protocol import RouterFactory, fit_on
from scout.routing.evaluation.scanner_option import ScannerOption, default_scanner
from scout.routing.evaluation.splits import SplitSpec

SWEEP_SEEDS = tuple(range(50))  # the paper's tuning seeds
_Z_SETTINGS = frozenset({"alpha", "cv_folds", "z_mode", "z_clip"})


@dataclass(frozen=True)
class SweepSpec:
    """Sweep ``router``'s ``param`` over ``values``, measuring regret on ``subspace``."""

    router: str
    param: str
    values: tuple[Any, ...]
    subspace: str = "c0"

    @property
    def key(self) -> str:
        return f"{self.router}.{self.param}"


def _paper(router: str, param: str, values: Sequence[Any], subspace: str = "c0") -> tuple[str, SweepSpec]:
    spec = SweepSpec(router, param, tuple(values), subspace)
    return spec.key, spec


PAPER_SWEEPS: dict[str, SweepSpec] = dict([
    _paper("scout", "beta", (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)),
    _paper("scout", "T", (0.1, 0.2, 0.5, 1.0, 2.0, 5.0)),
    _paper("scout", "lr", (1e-5, 3e-5, 1e-4, 3e-4, 1e-3)),
    _paper("scout", "epochs", (1, 2, 5, 10, 20, 40)),
    _paper("scout", "alpha", (1e0, 1e1, 1e2, 1e3, 1e4, 1e5), "c"),
    _paper("scout-nodc", "beta", (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)),
    _paper("scout-nodc", "T", (0.1, 0.2, 0.5, 1.0, 2.0, 5.0)),
    _paper("scout-nodc", "lr", (1e-5, 3e-5, 1e-4, 3e-4, 1e-3)),
    _paper("scout-nodc", "epochs", (1, 5, 10, 25, 50)),
    _paper("knn", "k", (1, 5, 10, 20, 40, 80, 160)),
    _paper("lr", "alpha", (1e2, 1e3, 1e4, 1e5, 1e6)),
])


def sweep_spec(router: str, param: str, values: Sequence[Any] | None = None,
               subspace: str | None = None) -> SweepSpec:
    """The paper's sweep of ``router.param``, or any setting with explicit ``values`` (and subspace, default C0)."""
    paper = PAPER_SWEEPS.get(f"{router}.{param}")
    if values is None and paper is None:
        raise InvalidInputError(f"no paper sweep for {router}.{param}; pass values, or use one of "
                                f"{sorted(PAPER_SWEEPS)}")
    values = tuple(paper.values if values is None else values)
    if not values:
        raise InvalidInputError(f"sweep {router}.{param} needs at least one value")
    return SweepSpec(router, param, values, subspace or (paper.subspace if paper else "c0"))


def sweep_seed(data: RoutingData, seed: int, factory: RouterFactory, spec: SweepSpec,
               split: SplitSpec = "reference",
               scanner: str | float | ScannerOption | None = None) -> list[dict[str, Any]]:
    """Rows {analysis, metric, seed, router, param, value, subspace, regret, baseline_regret}, one per value.

    ``value`` is the router's checked setting (a command-line "0.5" is stored as 0.5). The scanner option
    defaults to the protocol's: the paper's perfect scanner for data without measured ones.
    """
    scanner = default_scanner(data.kinds) if scanner is None else scanner
    if spec.router == "scout" and spec.subspace == "c0" and spec.param not in _Z_SETTINGS:
        factory = partial(factory, z_mode="equal")  # C0 ignores z-hat (module docstring)
    rows = []
    for value in spec.values:
        fit = fit_on(data, partial(factory, **{spec.param: value}), spec.router, seed, split, scanner)
        res = fit.subspace(spec.subspace)
        used = getattr(fit.router, "params", {}).get(spec.param, value)
        rows.append({"analysis": "sweep", "metric": data.metric, "seed": int(seed), "router": spec.router,
                     "param": spec.param, "value": used, "subspace": spec.subspace, "regret": res.regret,
                     "baseline_regret": res.baseline_regret})
    return rows


def sweep_summary(rows: Iterable[Mapping[str, Any]], convention: str = "ycb") -> list[dict[str, Any]]:
    """Per (metric, router, param, subspace, value): mean ± SE over seeds, raw and normalised (summary.py)."""
    return regret_summary(rows, ("metric", "router", "param", "subspace", "value"), convention)
