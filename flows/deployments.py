"""Flows for scheduled deployments: the incremental data build and the router retrain, each a chain of
scout's stage flows (flows/stages.py) run as subflows on one Dask cluster (deploy/prefect.yaml, `scout serve`)."""

from __future__ import annotations

from pathlib import Path

from prefect import flow

from flows.environment import configure_environment, shared_cluster, writer_session
from flows.pipeline import PipelineConfig, flow_runs, run_flows


def _config(stages: tuple[str, ...], **given) -> PipelineConfig:
    """A pipeline config of ``stages`` with the given parameters; None takes the stage table's default."""
    return PipelineConfig(stages=stages, **{k: v for k, v in given.items() if v is not None})


def _run(data_dir: str, config: PipelineConfig, dataset: str | None, dask_address: str | None,
         workers: int) -> list[dict]:
    configure_environment(Path(data_dir))
    summaries: list[dict] = []
    with writer_session(Path(data_dir)), shared_cluster(dask_address, workers) as address:
        run_flows(flow_runs(config, dataset), Path(data_dir), address, summaries.append)
    return summaries


@flow(name="incremental", log_prints=True)
def incremental_flow(data_dir: str, dataset: str | None = None, protocols: list[str] | None = None,
                     lightings: list[str] | None = None, size: int | None = None, models: list[str] | None = None,
                     metrics: list[str] | None = None, extractor: str | None = None,
                     dask_address: str | None = None, workers: int = 2) -> list[dict]:
    """generate → reconstruct → score → features, each only on missing cells (new objects, models, metrics)."""
    config = _config(("generate", "reconstruct", "score", "features"), protocols=protocols, lightings=lightings,
                     size=size, models=models, metrics=metrics, extractor=extractor)
    return _run(data_dir, config, dataset, dask_address, workers)


@flow(name="retrain", log_prints=True)
def retrain_flow(data_dir: str, metric: str | None = None, routers: list[str] | None = None,
                 seeds: list[int] | None = None, dataset: str | None = None, extractor: str | None = None,
                 dask_address: str | None = None, workers: int = 2) -> list[dict]:
    """Fit the scout router on the current score matrix, then rerun the evaluation protocol over seeds."""
    config = _config(("train", "evaluate"), train_metric=metric, eval_metrics=[metric] if metric else None,
                     routers=routers, seeds=seeds, extractor=extractor)
    return _run(data_dir, config, dataset, dask_address, workers)
