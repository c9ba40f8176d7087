"""One seed of one appendix analysis (scout/routing/evaluation/experiments/) on the data artifact the flow wrote,
returned as rows of the analysis's warehouse table; the flow stores them (workers never write the warehouse)."""

from __future__ import annotations

import json
from typing import Any

from schemas.rows import PolicyRow, ProxyAblationRow, Row, ScalabilityRow, SweepRow
from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments.policy import policy_seed
from scout.routing.evaluation.experiments.proxy_ablation import proxy_ablation_seed
from scout.routing.evaluation.experiments.scalability import scalability_seed
from scout.routing.evaluation.experiments.sweeps import SweepSpec, sweep_seed
from scout.routing.registry import RouterSettings
from tasks.evaluate import load_eval_data, split_from_options, torch_threads
from tasks.memory import worker_task

ROW_MODELS: dict[str, type[Row]] = {"proxy_ablation": ProxyAblationRow, "scalability": ScalabilityRow,
                                    "sweep": SweepRow, "policy": PolicyRow}


def _seed_rows(analysis: str, data: RoutingData, seed: int, factory: RouterSettings, options: dict
               ) -> list[dict[str, Any]]:
    split, scanner, variant = split_from_options(options["split"]), options.get("scanner"), options["variant"]
    if analysis == "proxy_ablation":
        return proxy_ablation_seed(data, seed, factory, split, scanner, subspaces=tuple(variant["subspaces"]))
    if analysis == "scalability":
        return scalability_seed(data, seed, factory, tuple(variant["routers"]), tuple(variant["counts"]),
                                tuple(variant["subspaces"]), variant["scanner_scores"], split)
    if analysis == "sweep":
        spec = SweepSpec(variant["router"], variant["param"], tuple(variant["values"]), variant["subspace"])
        return sweep_seed(data, seed, factory, spec, split, scanner)
    if analysis == "policy":
        return policy_seed(data, seed, factory, tuple(variant["routers"]), tuple(variant["subspaces"]),
                           split=split, scanner=scanner)
    raise InvalidInputError(f"unknown analysis {analysis!r}; known: {sorted(ROW_MODELS)}")


def table_row(analysis: str, run_id: str, row: dict[str, Any], index: int) -> dict[str, Any]:
    """A per-seed function's row as a row of the analysis's table (``index``: its position among the seed's rows)."""
    fields = {k: v for k, v in row.items() if k not in ("analysis", "metric")}
    if analysis == "policy":
        fields["group_label"], fields["n_rows"] = str(fields.pop("group")), fields.pop("rows")
    if analysis == "sweep":
        fields["value_index"], fields["value"] = index, json.dumps(fields["value"])
    return ROW_MODELS[analysis](run_id=run_id, **fields).to_row()


def experiment_seed(data_uri: str, analysis: str, seed: int, options: dict, run_id: str) -> dict[str, list[dict]]:
    """{table: rows} of ``analysis`` on ``seed`` for run ``run_id``; ``options`` holds metric, profile, overrides,
    split, scanner and the analysis's own ``variant`` (routers, counts, sweep, ...), all plain JSON."""
    torch_threads()
    data = RoutingData.from_arrays(load_eval_data(data_uri), metric=options["metric"])
    factory = RouterSettings(options["metric"], options.get("profile"), options.get("overrides") or {})
    rows = _seed_rows(analysis, data, int(seed), factory, options)
    return {ROW_MODELS[analysis].TABLE: [table_row(analysis, run_id, r, i) for i, r in enumerate(rows)]}


experiment_seed_task = worker_task("experiment-seed")(experiment_seed)
