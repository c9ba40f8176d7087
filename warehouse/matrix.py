"""What routers train on: one metric's score matrix with features and row metadata, and which features to use."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError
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
    inputs: list[str] | None = None  # every input the features read (None: unknown, e.g. imported features)


def load_training_data(wh: Warehouse, metric: str, extractor: str, extractor_version: str,
                       dataset: str | None = None, models: list[str] | None = None) -> ScoreMatrix:
    """Pivot ``score_long`` for ``metric``; views lacking a model's score or the features are left out."""
    long = wh.query("""
        SELECT s.view_id, s.object_name, s.category, s.elevation, s.lighting, s.model, s.kind, s.value,
               s.failed, s.direction
        FROM score_long s WHERE s.metric = ? AND (? IS NULL OR s.dataset = ?)
        ORDER BY s.view_id, s.kind DESC, s.model""", [metric, dataset, dataset]).to_pydict()
    if not long["view_id"]:
        raise InvalidInputError(f"no scores for metric {metric!r}{f' in dataset {dataset!r}' if dataset else ''};"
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
                                             long["lighting"][i]), "S": {}, "F": {}})
        row["S"][long["model"][i]] = long["value"][i]
        row["F"][long["model"][i]] = long["failed"][i]
    stored = wh.rows("SELECT view_id, vector, inputs FROM features WHERE extractor = ? AND extractor_version = ?",
                     [extractor, extractor_version])
    feats = {view: vector for view, vector, _ in stored}
    keep = [v for v, r in rows.items() if len(r["S"]) == len(names) and v in feats]
    read = {view: inputs for view, _, inputs in stored}
    if not keep:
        raise InvalidInputError(f"no view has both {extractor} features and {metric} scores for all of {names};"
                                " run `scout features` and `scout score`")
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
        extractor=extractor, extractor_version=extractor_version, inputs=_union(read[v] for v in keep))


def _union(per_view) -> list[str] | None:
    """Every input any training view's features read, in canonical order; None if any view's is unknown."""
    from scout.features.inputs import FEATURE_INPUTS

    seen: set[str] = set()
    for inputs in per_view:
        if inputs is None:
            return None
        seen.update(inputs)
    return [name for name in FEATURE_INPUTS if name in seen]


def dataset_extractor(wh: Warehouse, dataset: str, extractor: str | None = None) -> tuple[str, str]:
    """(extractor, version) of the dataset's features: the named extractor (or its only one), latest version."""
    found = wh.rows("""
        SELECT f.extractor, f.extractor_version, max(f.created_at) AS latest, count(*) AS n
        FROM features f JOIN views v USING (view_id) JOIN objects o USING (object_id)
        WHERE o.dataset = ? AND (? IS NULL OR f.extractor = ?)
        GROUP BY ALL ORDER BY latest DESC, n DESC, f.extractor_version""", [dataset, extractor, extractor])
    if not found:
        raise DatasetFeaturesError(f"dataset {dataset!r} has no {extractor or 'image'} features; run "
                                   f"`scout features`{f' --extractor {extractor}' if extractor else ''} first")
    names = sorted({r[0] for r in found})
    if len(names) > 1:
        raise DatasetFeaturesError(f"dataset {dataset!r} has features of several extractors {names}; pick one "
                                   f"with --extractor")
    return found[0][0], found[0][1]


def resolve_extractor(wh: Warehouse, extractor: str, dataset: str | None) -> tuple[str, str]:
    """(name, version) of the features to train on: the registered extractor's current version, or for an
    imported dataset (``imported:<name>``) the version stored with its features."""
    if extractor.startswith("imported:"):
        return dataset_extractor(wh, dataset or extractor.split(":", 1)[1], extractor)
    from scout.features.registry import get_extractor
    ext = get_extractor(extractor)
    return ext.name, ext.version
