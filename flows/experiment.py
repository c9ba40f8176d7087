"""Flow `experiment`: one of the paper's appendix analyses over metrics and seeds (one Dask task per seed), each
seed's rows stored by this process in one transaction; a rerun computes only the seeds a run lacks.

A run is (analysis, data, metric, split, scanner option, router settings, the analysis's variant: its routers,
scanner counts or sweep); seeds are its rows, so adding seeds to a finished run computes only the new ones.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prefect import flow

from flows.checks import check_evaluation_options
from flows.collect import collect
from flows.evaluate import data_selection, fingerprint_of
from schemas.rows import ExperimentRunRow
from scout.errors import InvalidInputError
from scout.ids import stable_hash
from scout.routing.evaluation.experiments.policy import POLICY_SUBSPACES
from scout.routing.evaluation.experiments.scalability import (
    SCALABILITY_ROUTERS, SCANNER_SCORES, default_subspaces, scanner_counts,
)
from scout.routing.evaluation.experiments.sweeps import PAPER_SWEEPS, sweep_spec
from scout.routing.evaluation.scanner_option import apply_scanner, default_scanner, parse_scanner
from scout.routing.registry import RouterSettings, check_overrides
from tasks.evaluate import write_eval_data
from tasks.experiment import ROW_MODELS, experiment_seed_task
from warehouse import Warehouse
from warehouse.experiments import plan_missing_seeds
from warehouse.matrix import ScoreMatrix, load_training_data, resolve_extractor

ANALYSES = tuple(ROW_MODELS)  # proxy_ablation, scalability, sweep, policy
DEFAULT_SEEDS = {"proxy_ablation": range(50, 200), "scalability": range(50, 200), "sweep": range(50),
                 "policy": range(50, 200)}  # the paper's: hyper-parameters tuned on 0-49, results on 50-199
POLICY_ROUTERS = ("scout", "scout-nodc", "knn", "lr")


def proxy_variant(subspaces: Sequence[str] = ("c",)) -> dict:
    """The proxy ablation's options: the subspaces measured (C: the only one z-hat can change)."""
    return {"subspaces": list(subspaces)}


def scalability_variant(max_scanners: int = 100, routers: Sequence[str] = SCALABILITY_ROUTERS,
                        scanner_scores: str = "graded", subspaces: Sequence[str] | None = None) -> dict:
    """0 … K scanner configurations (the reference's K values up to ``max_scanners``), C0 and C_dep, and C for K ≤ 100."""
    if scanner_scores not in SCANNER_SCORES:
        raise InvalidInputError(f"--scanner-scores must be one of {', '.join(SCANNER_SCORES)}, got {scanner_scores!r}")
    counts = scanner_counts(max_scanners)
    return {"routers": list(routers), "counts": list(counts), "scanner_scores": scanner_scores,
            "subspaces": list(default_subspaces(counts) if subspaces is None else subspaces)}


def sweep_variants(router: str | None = None, param: str | None = None, values: Sequence[Any] | None = None,
                   subspace: str | None = None) -> list[dict]:
    """One variant per sweep: the one named (its values checked against the router's settings), every paper sweep
    of ``router``, or every paper sweep (PAPER_SWEEPS) when neither is given."""
    if param is None:
        if values is not None:
            raise InvalidInputError("--values needs --param (which setting they are values of)")
        keys = [k for k, spec in PAPER_SWEEPS.items() if router in (None, spec.router)]
        if not keys:
            raise InvalidInputError(f"the paper sweeps no setting of {router!r}; give --param, or a router of "
                                    f"{sorted({s.router for s in PAPER_SWEEPS.values()})}")
        specs = [PAPER_SWEEPS[k] for k in keys]
    else:
        if router is None:
            raise InvalidInputError("--param needs --router (whose setting it is)")
        specs = [sweep_spec(router, param, values, subspace)]
    out = []
    for spec in specs:
        checked = [check_overrides({spec.key: v})[spec.router][spec.param] for v in spec.values]
        out.append({"router": spec.router, "param": spec.param, "values": checked, "subspace": spec.subspace})
    return out


def policy_variant(routers: Sequence[str] = POLICY_ROUTERS, subspaces: Sequence[str] = POLICY_SUBSPACES) -> dict:
    unknown = sorted(set(subspaces) - set(POLICY_SUBSPACES))
    if unknown:
        raise InvalidInputError(f"policy subspaces {unknown} are not measured; use {', '.join(POLICY_SUBSPACES)}")
    return {"routers": list(routers), "subspaces": list(subspaces)}


def variant_routers(analysis: str, variant: dict) -> list[str]:
    """The routers a variant fits (their settings are recorded with the run)."""
    if analysis == "proxy_ablation":
        return ["scout"]
    return [variant["router"]] if analysis == "sweep" else list(variant["routers"])


def variant_label(analysis: str, variant: dict) -> str:
    return f"{variant['router']}.{variant['param']}" if analysis == "sweep" else analysis


@dataclass(frozen=True)
class PlannedRun:
    """One (metric, variant) run: its experiment_runs row, the options its tasks get, and its missing seeds."""

    row: ExperimentRunRow
    options: dict
    label: str
    missing: list[int]


def plan_experiment(wh: Warehouse, analysis: str, metrics: list[str], variants: list[dict],
                    seeds: list[int] | None = None, dataset: str | None = None,
                    train_datasets: list[str] | None = None, test_dataset: str | None = None,
                    extractor: str | None = None, split: str = "reference", scanner: str | None = None,
                    profile: str | None = None, overrides: dict[str, Any] | None = None,
                    loaded: dict[str, ScoreMatrix] | None = None) -> tuple[list[PlannedRun], dict[str, ScoreMatrix]]:
    """Every (metric, variant) run of ``analysis`` with the seeds it lacks, and each metric's data (taken from
    ``loaded`` when there, so several analyses of one command load it once)."""
    if analysis not in ANALYSES:
        raise InvalidInputError(f"unknown analysis {analysis!r}; use one of {', '.join(ANALYSES)}")
    seeds = list(DEFAULT_SEEDS[analysis] if seeds is None else seeds)
    check_evaluation_options(None, None, seeds)
    selection, split_option, label = data_selection(dataset, train_datasets, test_dataset, split)
    planned, matrices = [], {} if loaded is None else loaded
    for metric in metrics:
        settings = RouterSettings(metric, profile, overrides or {})
        ext_name, ext_version = resolve_extractor(wh, extractor, selection)
        if metric not in matrices:
            matrices[metric] = load_training_data(wh, metric, ext_name, ext_version, selection)
        data = matrices[metric]
        fingerprint = fingerprint_of(data, split_option)
        used_scanner = None if analysis == "scalability" else scanner or default_scanner(data.kinds)
        if used_scanner is not None:  # e.g. 'measured' without measured scanners: refused here, not in every task
            apply_scanner(parse_scanner(used_scanner), data.S[:1], data.kinds, data.models, data.higher_is_better)
        for variant in variants:
            record = settings.record(variant_routers(analysis, variant))
            options = {"metric": metric, "profile": profile, "overrides": dict(overrides or {}),
                       "split": split_option, "scanner": used_scanner, "variant": variant}
            identity = {k: v for k, v in options.items() if k != "overrides"}  # their effect is in the record
            run_id = "exp_" + stable_hash(analysis, label, ext_name, ext_version, fingerprint, identity,
                                          record["routers"])
            params = {**options, "settings": record, "extractor": ext_name, "extractor_version": ext_version,
                      "models": data.models, "kinds": data.kinds, "fingerprint": fingerprint,
                      "n_rows": int(len(data.S)), "n_objects": int(len(set(data.objects.tolist())))}
            row = ExperimentRunRow(run_id=run_id, analysis=analysis, dataset=label, metric=metric, params=params)
            planned.append(PlannedRun(row, options, f"{metric} {variant_label(analysis, variant)}",
                                      plan_missing_seeds(wh, run_id, analysis, seeds)))
    return planned, matrices


@flow(name="experiment", log_prints=True)
def experiment_flow(data_dir: str, analysis: str, metrics: list[str], variants: list[dict],
                    seeds: list[int] | None = None, dataset: str | None = None,
                    train_datasets: list[str] | None = None, test_dataset: str | None = None,
                    extractor: str | None = None, split: str = "reference", scanner: str | None = None,
                    profile: str | None = None, overrides: dict[str, Any] | None = None) -> dict:
    """Every (metric, variant) run of ``analysis`` on its missing ``seeds`` (plan_experiment); returns the run ids
    with the counts."""
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    planned, matrices = plan_experiment(wh, analysis, metrics, variants, seeds, dataset, train_datasets,
                                        test_dataset, extractor, split, scanner, profile, overrides)
    futures, labels = [], []
    for run in planned:
        wh.insert("experiment_runs", [run.row])
        if run.missing:
            data = matrices[run.row.metric]
            uri = write_eval_data(data, run.row.params["fingerprint"], str(wh.artifacts_dir))
            futures += [experiment_seed_task.submit(uri, analysis, seed, run.options, run.row.run_id)
                        for seed in run.missing]
            labels += [f"{run.label} seed {seed}" for seed in run.missing]

    def store(rows: dict[str, list[dict]]) -> int:  # one seed's rows land together
        return sum(wh.insert_many(rows).values())

    done = collect(futures, labels, store, f"experiment {analysis}", unit="seeds")
    return {"stage": f"experiment {analysis}", "analysis": analysis, "run_ids": [r.row.run_id for r in planned],
            "computed": done.stored, "seeds_computed": len(futures) - done.failed_units, "failed": done.failed_units,
            "failures": done.failures, "seconds": round(time.perf_counter() - start, 2)}
