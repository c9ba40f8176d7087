"""Flow `evaluate`: the paper's protocol over seeds (one Dask task per seed), each seed's rows in one transaction."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from prefect import flow

from flows.checks import (check_dataset, check_evaluation_options, check_evaluation_split, check_routers,
                          training_objects)
from flows.collect import collect
from schemas.rows import EvaluationRunRow
from scout.errors import InvalidInputError
from scout.ids import stable_hash
from scout.routing.evaluation.deferral import lambda_max
from scout.routing.evaluation.splits import CrossDatasetSplit
from scout.routing.registry import ROUTERS
from scout.routing.runtime.artifact import data_fingerprint
from tasks.evaluate import evaluate_seed_task, write_eval_data_task
from warehouse import Warehouse
from warehouse.costs import family_costs, model_costs
from warehouse.matrix import ScoreMatrix, load_training_data, resolve_extractor
from warehouse.npz.io import RELEASE_MODELS
from warehouse.plan import plan_missing_evaluations

ALL_ROUTERS = [name for name in ROUTERS if name != "always"]  # 'always' needs a model: always:<model>
ALL_SUBSPACES = ["c0", "c", "c_dep"]
ALL_FAMILIES = ["latency", "memory", "latency_memory"]


CV_FOLDS = 5  # the cross-dataset split's folds over the training objects (splits.split_cross_dataset)
PAPER_SCANNER_LATENCY_S = 289.0  # the paper's laser scanner option (REFERENCE §9b LATENCY[-1])


def pool_family_costs(wh: Warehouse, models: list[str], kinds: list[str], scanner_added: bool) -> dict:
    """Deferral-family cost vectors for this pool: the paper's for the imported paper models, else the declared and
    measured costs (plus the paper's scanner latency when a fixed scanner column is appended); a scout-written
    file's imported models carry their pool model's declared costs (warehouse/npz/io.py)."""
    paper = {f"imported.{name}" for name, _, _ in RELEASE_MODELS.values()}
    if all(m in paper for m in models):
        return {}
    costs = family_costs(model_costs(wh, models), models, kinds)
    if scanner_added and costs:
        costs["latency"] = costs["latency"] + [PAPER_SCANNER_LATENCY_S]
    return costs


def data_selection(dataset: str | None, train_datasets: list[str] | None, test_dataset: str | None, split: str
                   ) -> tuple[str | list[str] | None, str | dict, str]:
    """(datasets to load, split as JSON, the run's dataset label): one dataset (or all) under the named split, or
    --train-datasets A,B --test-dataset C (train on A and B, measure on every view of C; seeds move the training
    side's folds only)."""
    if not train_datasets and not test_dataset:
        return dataset, split, dataset or "all"
    if not train_datasets or not test_dataset or dataset is not None:
        raise InvalidInputError("a cross-dataset run needs both --train-datasets A,B and --test-dataset C, and no "
                                "--dataset (the test dataset is the one measured)")
    cross = CrossDatasetSplit(tuple(train_datasets), test_dataset)
    return [*cross.train, cross.test], {"train": list(cross.train), "test": cross.test}, cross.label


def check_data_selection(wh: Warehouse, metric: str, dataset: str | None, train_datasets: list[str] | None,
                         test_dataset: str | None, split: str, seeds: list[int]) -> None:
    """Before anything starts: the datasets exist, and the split can be drawn (the seeds' object-disjoint split, or a
    cross-dataset split's folds over the training objects)."""
    selection, _, label = data_selection(dataset, train_datasets, test_dataset, split)
    if not isinstance(selection, list):
        check_dataset(wh, dataset)
        check_evaluation_split(wh, metric, dataset, split, seeds)
        return
    for name in selection:
        check_dataset(wh, name)
    train = {(d, o) for d in train_datasets or [] for o in training_objects(wh, metric, d)}
    training_objects(wh, metric, test_dataset)  # the test side has scored views
    if len(train) < CV_FOLDS:
        raise InvalidInputError(f"{label}: {len(train)} training objects have {metric} scores, too few for the "
                                f"{CV_FOLDS} folds over them; add objects to {', '.join(train_datasets or [])}")


def fingerprint_of(data: ScoreMatrix, split: str | dict) -> str:
    """The data's digest; a cross-dataset run's includes each row's dataset, which decides its split."""
    arrays = (data.X, data.S, data.objects.astype(str))
    return data_fingerprint(*arrays, *((data.datasets.astype(str),) if isinstance(split, dict) else ()))


@flow(name="evaluate", log_prints=True)
def evaluate_flow(data_dir: str, metric: str, dataset: str | None = None, routers: list[str] | None = None,
                  seeds: list[int] | None = None, subspaces: list[str] | None = None,
                  families: list[str] | None = None, extractor: str = "handcrafted", split: str = "reference",
                  scanner: str | float | None = None, profile: str | None = None,
                  train_datasets: list[str] | None = None, test_dataset: str | None = None) -> dict:
    start = time.perf_counter()
    routers = routers or ALL_ROUTERS
    seeds = list(seeds if seeds is not None else range(50, 200))
    check_routers(routers)  # before anything starts, not inside each seed's task
    check_evaluation_options(subspaces, families, seeds)
    selection, split_option, label = data_selection(dataset, train_datasets, test_dataset, split)
    wh = Warehouse(Path(data_dir))
    ext_name, ext_version = resolve_extractor(wh, extractor, selection)
    data = load_training_data(wh, metric, ext_name, ext_version, selection)
    has_inv = any(k != "viewpoint_dependent" for k in data.kinds)
    if scanner is None and not has_inv:
        scanner = "perfect"  # as the release does for data without a view-invariant column
    costs = pool_family_costs(wh, data.models, data.kinds, scanner_added=scanner is not None and not has_inv)
    fingerprint = fingerprint_of(data, split_option)
    options = {"metric": metric, "profile": profile, "split": split_option, "scanner": scanner,
               "subspaces": subspaces or ALL_SUBSPACES, "families": ALL_FAMILIES if families is None else families,
               "costs": costs or None}
    if costs:  # the λ grid's end per family is part of the run (it follows the pool's own costs: lambda_max)
        options["lambda_max"] = {name: lambda_max(name, np.asarray(vector)) for name, vector in costs.items()}
    run_id = "eval_" + stable_hash(label if isinstance(split_option, dict) else dataset, metric, ext_name, ext_version,
                                   fingerprint, sorted(routers), seeds, options)
    uri = write_eval_data_task(data, fingerprint, str(wh.artifacts_dir))  # in this process: the data are here
    todo = plan_missing_evaluations(wh, run_id, routers, seeds)
    run = {"run_id": run_id, "dataset": label, "metric": metric}
    params = {**options, "routers": routers, "seeds": seeds, "extractor": ext_name, "extractor_version": ext_version,
              "models": data.models, "kinds": data.kinds, "fingerprint": fingerprint, "data_uri": uri}
    wh.insert("evaluation_runs", [EvaluationRunRow(**run, params=params)])
    futures = [evaluate_seed_task.submit(uri, seed, missing, options, run) for seed, missing in todo.items()]

    def store(rows: dict[str, list[dict]]) -> int:  # one seed's tables land together, so a stopped run resumes per seed
        return wh.insert_many(rows).get("evaluations", 0)

    done = collect(futures, [f"seed {s}" for s in todo], store, "evaluate", unit="seeds")
    return {"stage": "evaluate", "run_id": run_id, "computed": done.stored, "failed": done.failed_units,
            "failures": done.failures, "seconds": round(time.perf_counter() - start, 2)}
