"""`scout pipeline`: every stage in order, each only on its missing cells, on one Dask cluster and one
Prefect API for the whole run, with one progress line per stage and a summary table."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from flows.environment import configure_environment, dask_task_runner, writer_session
from flows.stages import STAGES, default, stage


@dataclass
class PipelineConfig:
    """What to build: which datasets, views, models, metrics, routers and seeds (defaults: flows/stages.py).

    A dataset spec may name its own ``protocols`` (e.g. ycb13 for the YCB scans only); the others get ``protocols``.
    """

    datasets: list[dict] = field(default_factory=lambda: default("catalog", "datasets"))
    protocols: list[str] = field(default_factory=lambda: default("generate", "protocols"))
    lightings: list[str] = field(default_factory=lambda: default("generate", "lightings"))
    size: int = default("generate", "size")
    models: list[str] | None = default("reconstruct", "models")
    metrics: list[str] | None = default("score", "metrics")
    extractor: str = default("features", "extractor")
    train_metric: str = default("train", "metric")
    eval_metrics: list[str] = field(default_factory=lambda: default("evaluate", "metrics"))
    routers: list[str] | None = default("evaluate", "routers")
    seeds: list[int] = field(default_factory=lambda: default("evaluate", "seeds"))
    stages: tuple[str, ...] = STAGES  # a subset runs only those (in pipeline order), e.g. for benchmarks


def dataset_name(spec: dict) -> str:
    """The warehouse's name of a dataset spec's dataset (flows/catalog.py: its name, else its source)."""
    return spec.get("name") or spec["source"]


def generate_params(config: PipelineConfig, dataset: str | None) -> list[dict]:
    """One generate run for all datasets, or one per dataset when a spec names its own protocols."""
    views = {"lightings": config.lightings, "width": config.size, "height": config.size}
    if not any(spec.get("protocols") for spec in config.datasets):
        return [{"protocols": config.protocols, **views, "dataset": dataset}]
    return [{"protocols": spec.get("protocols") or config.protocols, **views, "dataset": dataset_name(spec)}
            for spec in config.datasets if dataset in (None, dataset_name(spec))]


def flow_runs(config: PipelineConfig, dataset: str | None = None) -> list[tuple[str, Callable[..., Any], dict]]:
    """(stage, flow, parameters) of every flow stage the config asks for (all but catalog and report), in order."""
    params = {
        "generate": generate_params(config, dataset),
        "reconstruct": [{"models": config.models}],
        "score": [{"metrics": config.metrics}],
        "features": [{"extractor": config.extractor}],
        "train": [{"metric": config.train_metric, "router": default("train", "router"), "extractor": config.extractor}],
        "evaluate": [{"metric": metric, "routers": config.routers, "seeds": config.seeds, "extractor": config.extractor}
                     for metric in config.eval_metrics],
    }
    return [(name, stage(name).load(), {"dataset": dataset, **p}) for name in STAGES
            if name in config.stages and name in params for p in params[name]]


def run_flows(runs: list[tuple[str, Callable[..., Any], dict]], data_dir: Path, address: str,
              record: Callable[[dict], None]) -> None:
    """Run each flow in turn on the Dask cluster at ``address``, recording its summary."""
    for _, flow_fn, params in runs:
        record(flow_fn.with_options(task_runner=dask_task_runner(address=address))(data_dir=str(data_dir), **params))


def run_pipeline(data_dir: Path, config: PipelineConfig, dask_address: str | None = None, workers: int = 2,
                 progress: Callable[[dict], None] = lambda summary: None) -> list[dict]:
    """Run catalog → generate → reconstruct → score → features → train → evaluate → report."""
    unknown = sorted(set(config.stages) - set(STAGES))
    if unknown:
        raise ValueError(f"unknown pipeline stages {unknown}; choose from {', '.join(STAGES)}")
    configure_environment(data_dir)
    with writer_session(data_dir):
        return _run_stages(data_dir, config, dask_address, workers, progress)


def _run_stages(data_dir: Path, config: PipelineConfig, dask_address: str | None, workers: int,
                progress: Callable[[dict], None]) -> list[dict]:
    """run_pipeline's stages, inside its writer session."""
    from warehouse import Warehouse

    wh = Warehouse(data_dir)
    summaries: list[dict] = []

    def record(summary: dict) -> None:
        summaries.append(summary)
        progress(summary)

    if "catalog" in config.stages:
        start = time.perf_counter()
        add_dataset = stage("catalog").load()
        added = 0
        for spec in config.datasets:
            added += add_dataset(wh, spec["source"], Path(spec["path"]) if spec.get("path") else None,
                                 spec.get("name"), spec.get("objects"), spec.get("seed", 0), spec.get("limit"))["added"]
        record({"stage": "catalog", "computed": added, "failed": 0, "seconds": round(time.perf_counter() - start, 2)})
    runs = flow_runs(config)
    if runs:
        from flows.run import run_environment

        with run_environment(data_dir, dask_address, workers) as address:
            run_flows(runs, data_dir, address, record)
    if "report" in config.stages:
        start = time.perf_counter()
        page = Path(data_dir) / "report" / "index.html"
        before = page.stat().st_mtime_ns if page.is_file() else None
        path = stage("report").load()(data_dir)
        record({"stage": "report", "computed": int(path.stat().st_mtime_ns != before), "failed": 0, "path": str(path),
                "seconds": round(time.perf_counter() - start, 2)})
    return summaries
