"""Which evaluation runs the report shows, and the ordering and number helpers its run sections share."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from report.html import caption, esc
from report.jobs import as_dict
from scout.errors import MissingResourceError
from warehouse.report_queries import ReportQueries

SUBSPACES = (("c0", "C₀"), ("c", "C"), ("c_dep", "C ∩ {c_inv = ∞}"))
FAMILIES = ("latency", "memory", "latency_memory")
BASELINE_ROUTER = "mean"  # the input-agnostic router every regret is normalized by
ORACLE_ROUTER = "oracle"


@dataclass(frozen=True)
class EvaluationRun:
    """One evaluation run the report shows (the latest per dataset and metric, or the one asked for)."""

    index: int
    run_id: str
    dataset: str
    metric: str
    params: dict
    created_at: str

    @property
    def heading(self) -> str:
        return f"{self.metric} on {self.dataset}"

    @property
    def routers(self) -> list[str]:
        return list(self.params.get("routers") or [])


def evaluation_runs(db: ReportQueries, run_id: str | None) -> list[EvaluationRun]:
    """The run asked for, else the latest run per (dataset, metric)."""
    if run_id is not None:
        rows = db.evaluation_run(run_id)
        if not rows:
            known = db.recent_run_ids(10)
            raise MissingResourceError(f"no evaluation run {run_id!r} in {db.path}; recent runs: {known or 'none'} "
                                       f"(run scout evaluate, or leave out the run id for the latest)")
    else:
        rows = db.latest_runs()
    return [EvaluationRun(i, r, d, m, as_dict(p), c) for i, (r, d, m, p, c) in enumerate(rows)]


def in_order(present: Sequence[str] | set[str], order: Sequence[str]) -> list[str]:
    """``present`` in the run's order (routers or models as evaluated), then any others alphabetically."""
    listed = [name for name in order if name in present]
    return listed + sorted(set(present) - set(listed))


def run_heading(run: EvaluationRun, what: str) -> str:
    split = run.params.get("split")
    cross = (caption(f"cross-dataset: trained on {', '.join(split['train'])} (the seeds split these only), measured "
                     f"on every view of {split['test']}") if isinstance(split, dict) else "")
    return f"<h3>{esc(what)}: {esc(run.heading)}</h3>" + caption(f"run {run.run_id}, created {run.created_at}") + cross


def finite(values: Sequence[object]) -> list[float] | None:
    """The values as floats if every one is a finite number, else None (the cell shows —)."""
    if not values or any(v is None or not math.isfinite(float(v)) for v in values):
        return None
    return [float(v) for v in values]
