"""Fit one router on a score matrix, save it as a safe artifact, and return its router_runs row."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Protocol

import numpy as np

from schemas.rows import RouterRunRow
from scout.routing.runtime.artifact import ArtifactMeta, save_router
from scout.routing.registry import make_router
from tasks.memory import worker_task


class ScoreMatrix(Protocol):
    """What a router trains on (warehouse.matrix.load_training_data gives it): one row per view."""

    X: np.ndarray
    S: np.ndarray
    objects: np.ndarray
    categories: np.ndarray
    kinds: list[str]
    models: list[str]
    higher_is_better: bool
    extractor: str
    extractor_version: str
    inputs: list[str] | None


def train_router(data: ScoreMatrix, router: str, metric: str, run_id: str, dataset: str | None, fingerprint: str,
                 costs: dict[str, dict[str, float]], target: str, seed: int = 0, profile: str | None = None) -> dict:
    """Fit ``router`` (the paper's defaults for ``metric``), write it to ``target`` and describe the run;
    ``seconds`` is the time to fit and save."""
    start = time.perf_counter()
    fitted = make_router(router, metric=metric, profile=profile).fit(
        data.X, data.S, data.objects, data.categories, data.kinds, data.higher_is_better, seed, names=data.models)
    meta = ArtifactMeta(feature_extractor=data.extractor, feature_extractor_version=data.extractor_version,
                        feature_dim=int(data.X.shape[1]), metric=metric, model_costs=costs,
                        training_fingerprint=fingerprint, notes={"dataset": dataset, "run_id": run_id},
                        feature_inputs=data.inputs)
    save_router(fitted, target, meta, overwrite=True)
    return RouterRunRow(
        run_id=run_id, router=router, dataset=dataset or "all", metric=metric, extractor=data.extractor,
        params=fitted.params if isinstance(fitted.params, dict) else {},
        models=[{"model": m, "kind": k, "costs": costs[m]} for m, k in zip(data.models, data.kinds)],
        train_fingerprint=fingerprint, n_train=int(data.X.shape[0]), artifact_uri=Path(target).resolve().as_uri(),
        seconds=time.perf_counter() - start).to_row()


train_router_task = worker_task("train-router")(train_router)
