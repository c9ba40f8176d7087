"""The stage commands: generate, reconstruct, score, features, train, evaluate. Each checks its inputs and
plans in this process first, and starts Prefect and Dask only when there is work."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.context import State, console, warehouse
from cli.options import (DaskAddress, Dataset, DatasetExtractor, Extractor, Format, OutputFormat, Size, Workers,
                         parse_routers, parse_seeds, split_list)
from cli.output import print_listing, print_stage_summary

app = typer.Typer()


@app.command()
def generate(
    protocol: str = typer.Option("gso15", help="Comma-separated protocols: gso15, ycb13, custom:E@A;E@A."),
    lighting: str = typer.Option("flash,surround", help="Comma-separated lighting rigs."),
    dataset: Dataset = None,
    limit: Optional[int] = typer.Option(None, min=1, help="At most this many objects."),
    size: Size = 256,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Render every missing view (ANTI JOIN against the warehouse), fanned out per object on Dask."""
    from flows.checks import check_dataset

    protocols, lightings = split_list(protocol), split_list(lighting)
    wh = warehouse()
    check_dataset(wh, dataset)
    from flows.generate import generate_flow, plan_generate, plan_ingest  # imports Prefect: after the checks
    from flows.run import run_flow

    plan = plan_generate(wh, dataset, protocols, lightings, size, size, limit=limit)
    real = plan_ingest(wh, dataset, limit)
    if not plan and not real:
        console.print("generate: up to date (0 views missing)")
        return
    console.print(f"generate: {sum(len(c) for _, c in plan)} views to render on {len(plan)} objects,"
                  f" {sum(len(ids) for _, _, ids in real)} real captures to ingest")
    print_stage_summary(run_flow(generate_flow, State.data_dir, dask_address, workers, protocols=protocols,
                                 lightings=lightings, dataset=dataset, width=size, height=size, limit=limit))


@app.command()
def reconstruct(
    models: Optional[str] = typer.Option(None, help="Comma-separated model names (default: every registered model)."),
    dataset: Dataset = None,
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Also rerun cells whose last run failed."),
    missing_resources: str = typer.Option(
        "skip", "--missing-resources",
        help="skip (with a warning) or stop, when no connected Dask worker offers a resource a model declares "
             "(e.g. GPU=1)."),
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Run every model of the pool on every view (and every view-invariant model on every object) that lacks a
    row; models that declare resources run only on workers that offer them."""
    from flows.checks import check_dataset
    from flows.pool import select_models
    from flows.reconstruct import MISSING_RESOURCES, plan_reconstruct, reconstruct_flow
    from flows.run import run_flow

    if missing_resources not in MISSING_RESOURCES:
        raise typer.BadParameter(f"use one of {', '.join(MISSING_RESOURCES)}", param_hint="--missing-resources")
    names = split_list(models) if models else None
    wh = warehouse()
    specs = select_models(names, wh)
    check_dataset(wh, dataset)
    cells = plan_reconstruct(wh, specs, dataset, retry_failed)
    if not cells:
        console.print("reconstruct: up to date (0 cells missing)")
        return
    console.print(f"reconstruct: {len(cells)} cells missing")
    print_stage_summary(run_flow(reconstruct_flow, State.data_dir, dask_address, workers, models=names,
                                 dataset=dataset, retry_failed=retry_failed, missing_resources=missing_resources))


@app.command()
def score(
    metrics: Optional[str] = typer.Option(None, help="Comma-separated metric names (default: all seven)."),
    dataset: Dataset = None,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Register and score every (reconstruction, metric) cell that lacks a score."""
    from flows.checks import check_dataset, check_metrics

    names = split_list(metrics) if metrics else None
    check_metrics(names or [])
    wh = warehouse()
    check_dataset(wh, dataset)
    from flows.run import run_flow  # imports Prefect: after the checks
    from flows.score import plan_score, score_flow, select_metrics

    chosen = select_metrics(names)
    plan = plan_score(wh, chosen, dataset)
    if not plan:
        console.print("score: up to date (0 cells missing)")
        return
    console.print(f"score: {sum(len(c) for c in plan.values())} reconstructions missing scores")
    print_stage_summary(run_flow(score_flow, State.data_dir, dask_address, workers, metrics=names, dataset=dataset))


@app.command()
def features(
    extractor: Extractor = "handcrafted",
    dataset: Dataset = None,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Compute image features for every view that lacks them."""
    from flows.checks import check_dataset
    from scout.features.registry import get_extractor

    wh = warehouse()
    check_dataset(wh, dataset)
    get_extractor(extractor)
    from flows.features import features_flow, plan_features  # imports Prefect: after the checks
    from flows.run import run_flow

    if not plan_features(wh, extractor, dataset):
        console.print("features: up to date (0 views missing)")
        return
    print_stage_summary(run_flow(features_flow, State.data_dir, dask_address, workers, extractor=extractor,
                                 dataset=dataset))


def missing_features_first(wh, extractor: str, dataset: str | None, stage: str) -> list[tuple]:
    """[(features_flow, params)] when views lack the extractor's features (they take milliseconds per view, so
    `scout train` and `scout evaluate` compute them in the same run), else []."""
    from flows.features import features_flow, plan_features

    if extractor.startswith("imported:"):
        return []  # an imported dataset's features came with it
    todo = plan_features(wh, extractor, dataset)
    if not todo:
        return []
    console.print(f"{stage}: {len(todo)} views lack {extractor} features; computing them first")
    return [(features_flow, {"extractor": extractor, "dataset": dataset})]


def check_training_inputs(wh, metric: str, routers: list[str], dataset: str | None, extractor: str) -> None:
    """What train and evaluate check before anything starts: dataset, metric, routers and extractor exist."""
    from flows.checks import check_dataset, check_extractor, check_metrics, check_routers

    check_dataset(wh, dataset)
    check_metrics([metric])
    check_routers(routers)
    check_extractor(wh, extractor, dataset)


@app.command()
def train(
    metric: str = typer.Option("dcd", help="Metric whose scores the router learns."),
    router: str = typer.Option("scout", help="Router name (scout, scout-nodc, zooter, routerdc, mlp, mf, knn, lr, mean, always:<model>)."),
    dataset: Dataset = None,
    extractor: DatasetExtractor = None,
    inputs: Optional[str] = typer.Option(
        None, help="What the robot can give the router: rgb, rgb,mask, ... (default: every input the views have; "
                   "`scout route` then needs each of them)."),
    out: Optional[Path] = typer.Option(None, help="Artifact directory (default: artifacts/routers/<run_id>)."),
    seed: int = typer.Option(0, min=0, help="Training seed."),
) -> None:
    """Train one router on the whole score matrix and save it as a safe artifact (computing missing features
    first); the artifact records which inputs its features read."""
    from flows.checks import check_training_folds
    from warehouse.matrix import default_extractor

    wh = warehouse()
    extractor = extractor or default_extractor(wh, dataset)
    if inputs is not None:
        from scout.features.inputs import parse_inputs
        from scout.features.registry import get_extractor
        from scout.features.restricted import restricted_name

        extractor = get_extractor(restricted_name(extractor, parse_inputs(inputs))).name
    check_training_inputs(wh, metric, [router], dataset, extractor)
    check_training_folds(wh, metric, dataset, router)
    from flows.run import run_flows  # imports Prefect: after the checks
    from flows.train import train_flow

    stages = missing_features_first(wh, extractor, dataset, "train")
    stages.append((train_flow, {"metric": metric, "router": router, "dataset": dataset, "extractor": extractor,
                                "out": str(out) if out else None, "seed": seed}))
    *computed, summary = run_flows(State.data_dir, stages, None, 1)
    for features_summary in computed:
        print_stage_summary(features_summary)
    console.print(f"train: {router} on {metric} -> {summary['artifact']} (run {summary['run_id']}; features "
                  f"{extractor} read {', '.join(summary.get('inputs') or ['unrecorded inputs'])})")


@app.command()
def evaluate(
    metric: str = typer.Option("dcd", help="Metric."),
    dataset: Optional[str] = typer.Option(None, help="Dataset (default: all)."),
    routers: str = typer.Option("all", help="Comma-separated routers, or all."),
    seeds: str = typer.Option("50-199", help="Seeds, e.g. 50-199 or 50,51."),
    subspaces: str = typer.Option("all", help="c0,c,c_dep or all."),
    families: str = typer.Option("all", help="latency,memory,latency_memory, all or none."),
    split: str = typer.Option("reference", help="reference (the release's split) or scout."),
    scanner: Optional[str] = typer.Option(None, help="Add a fixed view-invariant option: perfect, none or a score."),
    extractor: DatasetExtractor = None,
    train_datasets: Optional[str] = typer.Option(
        None, help="Comma-separated datasets to train on (with --test-dataset; seeds split these only)."),
    test_dataset: Optional[str] = typer.Option(None, help="The dataset measured, every view of it (with "
                                                          "--train-datasets)."),
    format: Format = OutputFormat.table,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Run the paper's evaluation protocol (regret on C0, C, C_dep; deferral curves and AIQ) over seeds, and print
    the normalized regret (with --format csv|json the stage line goes to stderr)."""
    from flows.checks import check_evaluation_options, check_evaluation_split, check_metrics, check_routers
    from flows.evaluate import check_data_selection, data_selection
    from scout.routing.scanner_option import parse_fixed_scanner
    from warehouse.lookups import regret_listing
    from warehouse.matrix import default_extractor, resolve_extractor

    fixed = parse_fixed_scanner(scanner)
    chosen, seed_list = parse_routers(routers), parse_seeds(seeds)
    chosen_subspaces = None if subspaces == "all" else split_list(subspaces)
    chosen_families = [] if families == "none" else (None if families == "all" else split_list(families))
    check_evaluation_options(chosen_subspaces, chosen_families, seed_list)
    train = split_list(train_datasets) if train_datasets else None
    selected, _, _ = data_selection(dataset, train, test_dataset, split)
    wh = warehouse()
    extractor = extractor or default_extractor(wh, selected)
    if isinstance(selected, list):  # a cross-dataset run
        check_metrics([metric])
        check_routers(chosen)
        check_data_selection(wh, metric, dataset, train, test_dataset, split, seed_list)
        resolve_extractor(wh, extractor, selected)
    else:
        check_training_inputs(wh, metric, chosen, dataset, extractor)
        check_evaluation_split(wh, metric, dataset, split, seed_list)
    from flows.evaluate import evaluate_flow  # imports Prefect: after the checks
    from flows.run import run_flows

    stages = [stage for name in (selected if isinstance(selected, list) else [dataset])
              for stage in missing_features_first(wh, extractor, name, "evaluate")]
    stages.append((evaluate_flow, {
        "metric": metric, "dataset": dataset, "routers": chosen, "seeds": seed_list,
        "subspaces": chosen_subspaces, "families": chosen_families,
        "extractor": extractor, "split": split, "scanner": None if fixed == "none" else fixed,
        "train_datasets": train, "test_dataset": test_dataset}))
    *computed, summary = run_flows(State.data_dir, stages, dask_address, workers)
    for stage_summary in (*computed, summary):
        print_stage_summary(stage_summary, to_stderr=format is not OutputFormat.table)
    print_listing(regret_listing(warehouse(read_only=True), summary["run_id"]), format,
                  "normalized regret (mean over seeds / input-agnostic)")
