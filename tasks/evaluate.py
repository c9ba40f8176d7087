"""The evaluation protocol's data artifact, and every requested router evaluated on one seed's split
(its data read from that artifact), returned as rows of the three evaluation tables."""

from __future__ import annotations

import io
from functools import partial
from typing import Protocol

import numpy as np

from schemas.rows import EvaluationChoiceRow, EvaluationCurveRow, EvaluationRow
from scout.routing.evaluation.protocol import evaluate_seed
from scout.routing.evaluation.splits import CrossDatasetSplit, SplitSpec
from scout.routing.registry import make_router
from tasks.artifacts import ArtifactStore, read_bytes
from tasks.memory import worker_task
from tasks.train import ScoreMatrix


class EvalData(ScoreMatrix, Protocol):
    """The score matrix with the row metadata the evaluation artifact keeps."""

    elevations: np.ndarray
    lightings: np.ndarray
    view_ids: np.ndarray


def write_eval_data(data: EvalData, fingerprint: str, artifacts_root: str) -> str:
    """Store the matrix the seeds evaluate on as ``eval-data/<fingerprint>.npz``; returns its URI."""
    buf = io.BytesIO()
    datasets = getattr(data, "datasets", None)  # each row's dataset, for the cross-dataset split
    np.savez(buf, X=data.X, S=data.S, objects=data.objects.astype(str), categories=data.categories.astype(str),
             kinds=np.asarray(data.kinds), models=np.asarray(data.models),
             higher_is_better=np.asarray(data.higher_is_better), elevations=data.elevations,
             lightings=data.lightings.astype(str), view_ids=data.view_ids.astype(str),
             **({} if datasets is None else {"datasets": np.asarray(datasets).astype(str)}))
    return ArtifactStore(artifacts_root).write_bytes(("eval-data", f"{fingerprint}.npz"), buf.getvalue())


def load_eval_data(uri: str) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(read_bytes(uri)), allow_pickle=False) as arrays:
        return {k: arrays[k] for k in arrays.files}


def split_from_options(split: str | dict) -> SplitSpec:
    """The split a flow passes as JSON: a name, or {"train": [A, B], "test": C} for a cross-dataset split."""
    return CrossDatasetSplit(tuple(split["train"]), split["test"]) if isinstance(split, dict) else split


def evaluate_one_seed(data_uri: str, seed: int, routers: list[str], options: dict, run: dict
                      ) -> dict[str, list[dict]]:
    """Rows of `evaluations`, `evaluation_curves` and `evaluation_choices` (each router's C0 choice and the
    best model on every test view) of evaluation run ``run`` (run_id, dataset, metric) on ``seed``."""
    torch_threads()
    data = load_eval_data(data_uri)
    factory = partial(make_router, metric=options.get("metric"), profile=options.get("profile"))
    split = split_from_options(options.get("split", "reference"))
    out: dict[str, list[dict]] = {"evaluations": [], "evaluation_curves": [], "evaluation_choices": []}
    for name in routers:
        result = evaluate_seed(
            data["X"], data["S"], data["objects"], data["categories"], list(data["kinds"]),
            bool(data["higher_is_better"]), factory, name, seed, split=split,
            subspaces=options["subspaces"], families=options["families"], scanner=options.get("scanner"),
            costs=options.get("costs"), model_names=list(data["models"]), datasets=data.get("datasets"))
        out["evaluations"] += [EvaluationRow(**run, **row).to_row() for row in result.evaluation_rows()]
        out["evaluation_curves"] += [EvaluationCurveRow(run_id=run["run_id"], **row).to_row()
                                     for row in result.curve_rows()]
        models = result.model_names
        out["evaluation_choices"] += [
            EvaluationChoiceRow(run_id=run["run_id"], router=name, seed=seed, view_id=str(data["view_ids"][i]),
                                chosen=models[c], best=models[b]).to_row()
            for i, c, b in zip(result.test_rows.tolist(), result.c0_choice.tolist(), result.c0_best.tolist())]
    return out


def torch_threads() -> None:
    import torch
    torch.set_num_threads(1)  # one Dask worker process per core


write_eval_data_task = worker_task("write-eval-data")(write_eval_data)
evaluate_seed_task = worker_task("evaluate-seed")(evaluate_one_seed)
