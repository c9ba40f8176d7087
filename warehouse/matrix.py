"""What routers train on: one metric's score matrix with features and row metadata, and which features to use."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
from scout.routing.evaluation.data import RoutingData
from warehouse.connect import Warehouse


class DatasetFeaturesError(InvalidInputError):
    """A dataset has no features of the requested extractor, or features of several when none was named."""


@dataclass
class ScoreMatrix:
    """One row per view with a score for every model (current versions), in a fixed column order."""

    X: np.ndarray                 # n x d features
    S: np.ndarray                 # n x k raw metric values
    failed: np.ndarray            # n x k: the reconstruction failed (its value is the worst value)
    view_ids: np.ndarray
    objects: np.ndarray           # object names (SCOUT's CV folds and splits are over objects)
    categories: np.ndarray
    elevations: np.ndarray
    lightings: np.ndarray
    models: list[str]
    kinds: list[str]
    higher_is_better: bool
    extractor: str
    extractor_version: str
    datasets: np.ndarray | None = None  # each view's dataset (the cross-dataset split needs it)
    inputs: list[str] | None = None  # every input the features read (None: unknown, e.g. imported features)

    def routing_data(self, metric: str | None = None) -> RoutingData:
        """The matrix as the evaluation and the appendix analyses take it (scout.routing.evaluation)."""
        return RoutingData(self.X, self.S, self.objects, self.categories, tuple(self.kinds), tuple(self.models),
                           self.higher_is_better, self.elevations, self.datasets, metric)


def _dataset_list(dataset: str | Sequence[str] | None) -> list[str] | None:
    return None if dataset is None else [dataset] if isinstance(dataset, str) else list(dataset)


def load_training_data(wh: Warehouse, metric: str, extractor: str, extractor_version: str,
                       dataset: str | Sequence[str] | None = None, models: list[str] | None = None) -> ScoreMatrix:
    """Pivot ``score_long`` for ``metric`` over one dataset, several, or all (None); views lacking a model's score
    or the features are left out."""
    datasets = _dataset_list(dataset)
    long = wh.query("""
        SELECT s.view_id, s.object_name, s.category, s.elevation, s.lighting, s.model, s.kind, s.value,
               s.failed, s.direction, s.dataset
        FROM score_long s WHERE s.metric = ? AND (? IS NULL OR list_contains(?, s.dataset))
        ORDER BY s.view_id, s.kind DESC, s.model""", [metric, datasets, datasets]).to_pydict()
    if not long["view_id"]:
        raise InvalidInputError(f"no scores for metric {metric!r}{f' in datasets {datasets}' if datasets else ''};"
                                " run `scout score` (or import data) first")
    kind_of = dict(zip(long["model"], long["kind"]))
    names = models or sorted(kind_of, key=lambda m: (kind_of[m] != "viewpoint_dependent", m))
    unknown = sorted(set(names) - set(kind_of))
    if unknown:
        raise InvalidInputError(f"models {unknown} have no {metric} scores; scored models: {sorted(kind_of)}")
    col = {m: j for j, m in enumerate(names)}
    rows: dict[str, dict] = {}
    for i, vid in enumerate(long["view_id"]):
        if long["model"][i] not in col:
            continue
        row = rows.setdefault(vid, {"meta": (long["object_name"][i], long["category"][i], long["elevation"][i],
                                             long["lighting"][i], long["dataset"][i]), "S": {}, "F": {}})
        row["S"][long["model"][i]] = long["value"][i]
        row["F"][long["model"][i]] = long["failed"][i]
    stored = wh.rows("SELECT view_id, vector, inputs FROM features WHERE extractor = ? AND extractor_version = ?",
                     [extractor, extractor_version])
    feats = {view: vector for view, vector, _ in stored}
    keep = [v for v, r in rows.items() if len(r["S"]) == len(names) and v in feats]
    read = {view: inputs for view, _, inputs in stored}
    if not keep:
        raise DatasetFeaturesError(
            f"no view has both {extractor} features (version {extractor_version}) and {metric} scores for all of "
            f"{names}; {features_on_offer(wh, datasets)}")
    directions = set(long["direction"])
    return ScoreMatrix(
        X=np.asarray([feats[v] for v in keep], dtype=np.float32),
        S=np.asarray([[rows[v]["S"][m] for m in names] for v in keep], dtype=float),
        failed=np.asarray([[rows[v]["F"][m] for m in names] for v in keep], dtype=bool),
        view_ids=np.asarray(keep), objects=np.asarray([rows[v]["meta"][0] for v in keep]),
        categories=np.asarray([rows[v]["meta"][1] or "Unknown" for v in keep]),
        elevations=np.asarray([np.nan if rows[v]["meta"][2] is None else rows[v]["meta"][2] for v in keep]),
        lightings=np.asarray([rows[v]["meta"][3] for v in keep]),
        models=list(names), kinds=[kind_of[m] for m in names], higher_is_better=directions == {"higher"},
        extractor=extractor, extractor_version=extractor_version,
        datasets=np.asarray([rows[v]["meta"][4] for v in keep]), inputs=_union(read[v] for v in keep))


def _union(per_view) -> list[str] | None:
    """Every input any training view's features read, in canonical order; None if any view's is unknown."""
    from scout.features.inputs import FEATURE_INPUTS

    seen: set[str] = set()
    for inputs in per_view:
        if inputs is None:
            return None
        seen.update(inputs)
    return [name for name in FEATURE_INPUTS if name in seen]


def available_extractors(wh: Warehouse, dataset: str | Sequence[str] | None = None) -> list[dict]:
    """The features stored for the dataset(s): one entry per (dataset, extractor, version) with its view count,
    newest first."""
    datasets = _dataset_list(dataset)
    rows = wh.rows("""
        SELECT o.dataset, f.extractor, f.extractor_version, count(*) AS views, max(f.created_at) AS latest
        FROM features f JOIN views v USING (view_id) JOIN objects o USING (object_id)
        WHERE ? IS NULL OR list_contains(?, o.dataset)
        GROUP BY ALL ORDER BY o.dataset, latest DESC, views DESC, f.extractor, f.extractor_version""",
                   [datasets, datasets])
    return [{"dataset": d, "extractor": e, "extractor_version": v, "views": n} for d, e, v, n, _ in rows]


def features_on_offer(wh: Warehouse, dataset: str | Sequence[str] | None) -> str:
    """A sentence for error messages: which extractors the dataset(s) have, and what to pass or run."""
    found = available_extractors(wh, dataset)
    where = "the warehouse" if dataset is None else f"dataset(s) {_dataset_list(dataset)}"
    if not found:
        return f"{where} has no features at all: run `scout features` first"
    listed = ", ".join(f"{f['extractor']} (version {f['extractor_version']}, {f['views']} views of "
                       f"{f['dataset']})" for f in found)
    return f"{where} has features of {listed}: pass one with --extractor, or run `scout features`"


def dataset_extractor(wh: Warehouse, dataset: str | Sequence[str], extractor: str | None = None) -> tuple[str, str]:
    """(extractor, version) of the dataset's features: the named extractor (or its only one), latest version.

    For several datasets (a cross-dataset run) the extractor and version must be common to all of them.
    """
    datasets = _dataset_list(dataset)
    found = [f for f in available_extractors(wh, datasets) if extractor is None or f["extractor"] == extractor]
    have = {d: [(f["extractor"], f["extractor_version"]) for f in found if f["dataset"] == d] for d in datasets}
    missing = [d for d, fs in have.items() if not fs]
    if missing:
        raise DatasetFeaturesError(f"dataset(s) {missing} have no {extractor or 'image'} features; "
                                   f"{features_on_offer(wh, datasets)}")
    common = set.intersection(*(set(fs) for fs in have.values()))
    names = sorted({e for e, _ in common})
    if not names:
        raise DatasetFeaturesError(f"datasets {datasets} share no feature extractor and version; "
                                   f"{features_on_offer(wh, datasets)}")
    if len(names) > 1:
        raise DatasetFeaturesError(f"dataset(s) {datasets} have features of several extractors {names}; pick one "
                                   f"with --extractor")
    first = have[datasets[0]]  # newest first
    return next(fv for fv in first if fv in common)


def default_extractor(wh: Warehouse, dataset: str | Sequence[str] | None) -> str:
    """The train and evaluate commands' default: the dataset's (or, without one, the warehouse's) imported features
    (``imported:<name>``) when those are its only features, else ``handcrafted``."""
    names = {f["extractor"] for f in available_extractors(wh, dataset)}
    return names.pop() if len(names) == 1 and next(iter(names)).startswith("imported:") else "handcrafted"


def resolve_extractor(wh: Warehouse, extractor: str | None, dataset: str | Sequence[str] | None) -> tuple[str, str]:
    """(name, version) of the features to train on.

    ``extractor`` None (the commands' default): the dataset's own extractor when it has exactly one (an
    imported dataset's ``imported:<name>``), or ``handcrafted`` without a dataset. An ``imported:<name>``
    extractor gives the version stored with its features; a registered one its current version.
    """
    if extractor is None:
        if dataset is None:
            extractor = "handcrafted"
        else:
            return dataset_extractor(wh, dataset)
    if extractor.startswith("imported:"):
        return dataset_extractor(wh, dataset or extractor.split(":", 1)[1], extractor)
    from scout.features.registry import get_extractor
    ext = get_extractor(extractor)
    return ext.name, ext.version
