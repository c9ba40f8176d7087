"""`scout pipeline`, `scout demo` and `scout benchmark-data`: every stage in order, incrementally."""

from __future__ import annotations

import time
from typing import Optional

import typer

from cli.context import State, console, warehouse
from cli.options import DaskAddress, Size, Workers, parse_routers, parse_seeds, split_list

app = typer.Typer()


def print_pipeline_line(summary: dict) -> None:
    extra = f" ({summary['failed']} failed)" if summary.get("failed") else ""
    console.print(f"[bold]{summary['stage']:>12}[/bold]  {summary.get('computed', 0):>6} computed{extra}"
                  f"  {summary['seconds']:>8.1f} s")
    for line in summary.get("failures", []):
        console.print(f"               [red]failed[/red] {line}")


def check_config(config) -> None:
    """Unknown stages, models, metrics and routers stop the run before anything starts."""
    from flows.checks import check_metrics, check_routers
    from flows.pipeline import STAGES
    from flows.pool import select_models
    from scout.errors import InvalidInputError

    unknown = sorted(set(config.stages) - set(STAGES))
    if unknown:
        raise InvalidInputError(f"unknown stages {unknown}; choose from {', '.join(STAGES)}")
    select_models(config.models, warehouse())  # the warehouse's pool: recipes it registered, minus removed models
    check_metrics([*(config.metrics or []), *config.eval_metrics, config.train_metric])
    check_routers(config.routers or [])


def run_pipeline_cli(config, dask_address: Optional[str], workers: int) -> None:
    from flows.pipeline import run_pipeline
    from tasks.console import quiet_expected_failures

    check_config(config)
    quiet_expected_failures()
    start = time.perf_counter()
    summaries = run_pipeline(State.data_dir, config, dask_address, workers, progress=print_pipeline_line)
    console.print(f"[bold]done[/bold] in {time.perf_counter() - start:.1f} s; warehouse {State.data_dir / 'warehouse.duckdb'}")
    for s in summaries:
        if s.get("path"):
            console.print(f"report: {s['path']}")
    if any(s.get("failures") for s in summaries):
        raise typer.Exit(1)


@app.command()
def pipeline(
    source: list[str] = typer.Option(["builtin"], "--source", help="Dataset source(s): builtin, ycb-pip, or SOURCE=PATH."),
    objects: int = typer.Option(24, min=1, help="builtin: number of objects."),
    limit: Optional[int] = typer.Option(None, min=1, help="At most this many objects per non-builtin source."),
    protocol: str = typer.Option("gso15", help="Comma-separated protocols."),
    lighting: str = typer.Option("flash,surround", help="Comma-separated lighting rigs."),
    size: Size = 256,
    models: Optional[str] = typer.Option(None, help="Comma-separated models (default: the whole pool)."),
    metrics: Optional[str] = typer.Option(None, help="Comma-separated metrics (default: all seven)."),
    eval_metrics: str = typer.Option("dcd", help="Metrics to evaluate routers on."),
    routers: str = typer.Option("all", help="Routers to evaluate."),
    seeds: str = typer.Option("50-199", help="Evaluation seeds."),
    stages: Optional[str] = typer.Option(None, help="Only these stages, e.g. generate,reconstruct (default: all)."),
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Run every stage incrementally: catalog, generate, reconstruct, score, features, train, evaluate, report."""
    from flows.pipeline import STAGES, PipelineConfig

    datasets = []
    for item in source:
        src, _, path = item.partition("=")
        datasets.append({"source": src, "path": path or None, "objects": objects if src == "builtin" else None,
                         "limit": None if src == "builtin" else limit})
    config = PipelineConfig(datasets=datasets, protocols=split_list(protocol), lightings=split_list(lighting),
                            size=size, models=split_list(models) if models else None,
                            metrics=split_list(metrics) if metrics else None, eval_metrics=split_list(eval_metrics),
                            train_metric=(split_list(eval_metrics) or ["dcd"])[0],  # trained on what is evaluated
                            routers=parse_routers(routers), seeds=parse_seeds(seeds),
                            stages=tuple(split_list(stages)) if stages else STAGES)
    run_pipeline_cli(config, dask_address, workers)


@app.command()
def demo(dask_address: DaskAddress = None, workers: Workers = 2) -> None:
    """The main job on the built-in dataset, sized for a laptop (see README: what the demo runs)."""
    from flows.presets import demo_config

    run_pipeline_cli(demo_config(), dask_address, workers)


@app.command("benchmark-data")
def benchmark_data(size: Size = 256,
                   seeds: str = typer.Option("50-199", help="Evaluation seeds (the paper's 150)."),
                   eval_metrics: str = typer.Option("dcd,cd_l1,iou", help="Metrics to evaluate routers on."),
                   builtin_objects: int = typer.Option(48, min=1, help="Built-in objects (gso15)."),
                   ycb_limit: Optional[int] = typer.Option(None, min=1, help="At most this many ycb-pip scans "
                                                           "(gso15 and ycb13; default: all 78)."),
                   stages: Optional[str] = typer.Option(None, help="Only these stages, e.g. catalog,generate,"
                                                        "reconstruct,score,features (default: all)."),
                   dask_address: DaskAddress = None, workers: Workers = 2) -> None:
    """The full benchmark warehouse: 78 ycb-pip scans + 48 builtin objects, gso15 and ycb13, flash and surround,
    the whole pool, all seven metrics, every router on the paper's seeds. Long; prints progress with an ETA per
    stage; stop it at any point (Ctrl-C, kill) and run it again to resume from what was stored. A smaller
    composition (--builtin-objects, --ycb-limit) grows into a larger one: a later run computes only the new cells."""
    import dataclasses

    from flows.pipeline import STAGES
    from flows.presets import benchmark_config

    config = benchmark_config(size, parse_seeds(seeds), split_list(eval_metrics), builtin_objects, ycb_limit)
    config = dataclasses.replace(config, stages=tuple(split_list(stages)) if stages else STAGES)
    run_pipeline_cli(config, dask_address, workers)
