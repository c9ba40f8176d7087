"""Import and export of the released SCOUT `.npz` format (warehouse.npz.format) into and out of the warehouse.

Import validates everything first, then writes dataset NAME (source "npz") in one transaction:
- one object per object name (lighting suffix stripped): mesh_uri NULL, category from the CSV or "Unknown"
  (an object listed twice keeps its last row, as the release does, with a warning);
- one view per row: protocol and renderer "imported", elevation and azimuth NULL (unknown), lighting
  flash2→flash, surround2→surround, realistic→real, no suffix→none (one-to-one, so export restores the
  suffix); its view_id hashes (object, lighting, k), k = the row's rank among its object's rows of that lighting;
- models `imported.hunyuan3d-2`, `imported.instantmesh`, `imported.trellis`, `imported.triposr` (version
  "release", the paper's declared latency_s and gpu_memory_gb; a scout-written file's own model names get
  the same prefix, and the declared costs and inputs of the pool's model of that name), one ok
  reconstruction without a mesh and one score per (row, model);
- the metric under version "release", and features under extractor `imported:NAME`, version = a sha256
  prefix of the embeddings.
Each object's `source_meta` keeps its rows' positions in the file (`npz_rows`, with `npz_views` beside
them) and any metadata columns after column 0 (`npz_extra`); the dataset's params keep the arrays' dtypes.
So export rebuilds the three arrays exactly, in file order (float64 embeddings come back rounded to
float32, the features table's type). Re-importing the same file adds nothing (every key is deterministic).

Versions: `current_models`/`current_metrics` keep the latest registered version per name and
`score_long` shows only those. Imported models are namespaced, so they never shadow a pipeline model. The
"release" metric row is registered at the epoch, so a pipeline version of the same metric always stays
current: an import never hides pipeline scores, but where the pipeline has its own version of the metric
the imported scores are hidden from `score_long` (import warns, export refuses, naming the version).

Export of a pipeline dataset writes its viewpoint-dependent models (load_training_data's column order, the
names in `model_names`), rows sorted by object, lighting, protocol, elevation, azimuth, and `all_metadata`
n×6: name+lighting suffix, view_id, category, protocol, elevation, azimuth (degrees, "" when unknown).
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
from collections import defaultdict
from datetime import datetime
from pathlib import Path

import numpy as np
import pyarrow as pa

from scout.catalog.mesh_io import path_to_uri
from scout.catalog.validate import fold_name
from scout.errors import InvalidInputError, MissingResourceError
from scout.ids import check_safe_name, file_sha256, object_id, recon_id, stable_hash
from scout.metrics.registry import BUILTIN_METRICS, get_metric
from scout.reconstruct.registry import list_models
from scout.routing.evaluation.splits import split_lighting
from warehouse.connect import Warehouse
from warehouse.matrix import ScoreMatrix, dataset_extractor, load_training_data
from warehouse.npz.format import NpzFormatError, ScoutNpz, read_category_rows, read_scout_npz, write_scout_npz
from warehouse.views import create_wide_view

IMPORT_METRICS = tuple(m.name for m in BUILTIN_METRICS)
RELEASE = "release"
MODEL_PREFIX = "imported."
PROTOCOL = RENDERER = "imported"
# Released column name -> (scout model name, paper's declared costs: latency s, GPU memory GB; appendix).
RELEASE_MODELS = {"Hunyuan3D": ("hunyuan3d-2", 30.0, 6.0), "InstantMesh": ("instantmesh", 10.0, 24.0),
                  "TRELLIS": ("trellis", 10.0, 16.0), "TripoSR": ("triposr", 0.5, 6.0)}
LIGHTING_OF_SUFFIX = {"flash2": "flash", "surround2": "surround", "realistic": "real", "": "none"}
SUFFIX_OF_LIGHTING = {light: suffix for suffix, light in LIGHTING_OF_SUFFIX.items()}
PIPELINE_METADATA = ("name", "view_id", "category", "protocol", "elevation", "azimuth")
# Registered "first", so any version the pipeline registers for the same metric stays the current one.
RELEASE_REGISTERED_AT = datetime(1970, 1, 1)
_SCOUT_MODEL_NAME = re.compile(r"^[a-z0-9][a-z0-9._-]*$")


class NpzImportError(InvalidInputError):
    """A well-formed SCOUT file cannot be imported (unknown metric, name taken) or a dataset cannot be exported."""


def released_name(obj: str, lighting: str) -> str:
    """Metadata column 0 of a view: the object name plus its lighting's released suffix."""
    if lighting not in SUFFIX_OF_LIGHTING:
        raise NpzImportError(f"lighting {lighting!r} has no released suffix; the format knows "
                             f"{sorted(SUFFIX_OF_LIGHTING)}")
    suffix = SUFFIX_OF_LIGHTING[lighting]
    return f"{obj}_{suffix}" if suffix else obj


def imported_view_id(object_id_: str, lighting: str, index: int) -> str:
    """Identity of the `index`-th image (file order) of an object under one lighting in an imported file."""
    return "view_" + stable_hash("imported-view", object_id_, lighting, int(index))


def _warehouse_models(model_names: tuple[str, ...], source: str) -> list[str]:
    """Namespaced warehouse model names of the file's columns (release names map to scout's model names)."""
    out = []
    for raw in model_names:
        base = RELEASE_MODELS[raw][0] if raw in RELEASE_MODELS else raw
        if not _SCOUT_MODEL_NAME.match(base):
            raise NpzFormatError(f"{source}: model_names entry {raw!r} is neither a SCOUT release model "
                                 f"{sorted(RELEASE_MODELS)} nor a scout model name (lowercase letters, digits, "
                                 f"'.', '_', '-'); rename the column")
        out.append(MODEL_PREFIX + base)
    if len(set(out)) != len(out):
        raise NpzFormatError(f"{source}: model_names {list(model_names)} name a model twice; give each column "
                             f"its own model")
    return out


def _categories(categories_csv: str | Path, objects: set[str]) -> tuple[dict[str, str], list[str]]:
    """Object (lighting stripped) -> category from a released `Model Name,Category` CSV, and warnings.

    An object listed more than once with different categories (the release's GSO file lists
    Arm_Hammer_Diaper_Pail_Refills_12_Pack_MFWkmoweejt twice) keeps its last row, as the release's
    dict(zip(...)) does; the warning names the object, the rows and both categories.
    """
    found: dict[str, list[tuple[int, str]]] = defaultdict(list)
    for row, name, category in read_category_rows(categories_csv):
        obj = split_lighting(name)[0]
        if obj in objects:
            found[obj].append((row, category))
    warnings = []
    for obj, listed in found.items():
        if len({c for _, c in listed}) > 1:
            rows = " and ".join(str(r) for r, _ in listed)
            cats = " and ".join(repr(c) for _, c in listed)
            warnings.append(f"{categories_csv}: object {obj!r} is listed {len(listed)} times (rows {rows}, counted "
                            f"from 0 after the header) as {cats}; keeping the last, {listed[-1][1]!r}, as the "
                            f"release's dict(zip(...)) does")
    return {obj: listed[-1][1] for obj, listed in found.items()}, warnings


def _check_values(data: ScoutNpz, metric: str, models: list[str], source: str) -> None:
    """Scores inside the metric's range (between its best and worst values) and object names that are safe names
    once accents are folded, as the folder loader requires (the release's 'Pokémon_...' objects pass and keep
    their names); a file that breaks either imports nothing."""
    spec = get_metric(metric)
    lo, hi = sorted((float(spec.best_value), float(spec.worst_value)))
    tol = 1e-9 * max(1.0, hi - lo)
    rows, cols = np.nonzero((data.y < lo - tol) | (data.y > hi + tol))
    if len(rows):
        first = [f"row {r} {models[c]}={data.y[r, c]:g}" for r, c in zip(rows[:3], cols[:3])]
        raise NpzImportError(f"{source}: {len(rows)} y_all values lie outside {metric}'s range [{lo:g}, {hi:g}] "
                             f"({spec.direction} is better; first: {', '.join(first)}); check that --metric names "
                             f"the metric y_all holds, or fix those rows")
    bad = []
    for obj in dict.fromkeys(data.object_names.tolist()):
        try:
            check_safe_name(fold_name(obj), "object name")
        except InvalidInputError:
            bad.append(obj)
    if bad:
        raise NpzImportError(f"{source}: all_metadata names {len(bad)} objects that are not safe names (first: "
                             f"{bad[:3]}); object names may hold letters, digits, '.', '_' and '-', starting with a "
                             f"letter or digit: rename them in column 0")


def _check_free(wh: Warehouse, name: str, identity: dict) -> None:
    """Refuse a dataset name that already holds anything but this very import."""
    rows = wh.rows("SELECT d.source, d.root_uri, d.params, (SELECT count(*) FROM objects o WHERE o.dataset = ?)"
                   " FROM (SELECT 1) LEFT JOIN datasets d ON d.dataset = ?", [name, name])
    source, root_uri, params, n_objects = rows[0]
    if source is None:
        if n_objects:
            raise NpzImportError(f"objects of dataset {name!r} exist without a datasets row; import under "
                                 f"another --name")
        return
    held = json.loads(params) if params else {}
    if source != "npz" or any(held.get(k) != v for k, v in identity.items()):
        what = f"{source} data" if source != "npz" else (f"{root_uri} (metric {held.get('metric')}, sha256 "
                                                         f"{str(held.get('sha256'))[:12]}…)")
        raise NpzImportError(f"dataset {name!r} already holds {what}; import this file under another --name")


def _hidden_scores(wh: Warehouse, dataset: str, metric: str, expected: int) -> str | None:
    """Why fewer than `expected` imported scores show in score_long, or None when all do."""
    shown, current = wh.rows("SELECT (SELECT count(*) FROM score_long WHERE dataset = ? AND metric = ?),"
                             " (SELECT metric_version FROM current_metrics WHERE metric = ?)",
                             [dataset, metric, metric])[0]
    if shown >= expected:
        return None
    return (f"{expected - shown} of {expected} imported {metric} scores of dataset {dataset!r} are hidden from "
            f"score_long (and routers): current_metrics keeps {metric} version {current!r}, which the pipeline "
            f"registered, and score_long shows one version per metric")


def _feature_table(view_ids: list[str], embeddings: np.ndarray, extractor: str, version: str) -> pa.Table:
    """Features rows as Arrow, built column-wise (a list of per-row dicts costs seconds on GSO-sized files)."""
    flat = pa.array(np.ascontiguousarray(embeddings, dtype=np.float32).ravel())
    vectors = pa.FixedSizeListArray.from_arrays(flat, embeddings.shape[1]).cast(pa.list_(pa.float32()))
    n = len(view_ids)
    return pa.table({"view_id": view_ids, "extractor": [extractor] * n, "extractor_version": [version] * n,
                     "dim": pa.array([embeddings.shape[1]] * n, pa.int32()), "vector": vectors})


def _import_rows(name: str, data: ScoutNpz, metric: str, models: list[str], categories: dict[str, str],
                 dataset_row: dict) -> dict[str, list[dict] | pa.Table]:
    """Every row of one import, keyed by table."""
    seen: dict[tuple[str, str], int] = defaultdict(int)
    layout: dict[str, dict] = {}
    view_rows, view_ids = [], []
    extra = data.metadata.ndim == 2
    for i, (obj, suffix) in enumerate(zip(data.object_names.tolist(), data.lightings.tolist())):
        oid = object_id(name, obj)
        lighting = LIGHTING_OF_SUFFIX[suffix]
        vid = imported_view_id(oid, lighting, seen[obj, lighting])
        seen[obj, lighting] += 1
        meta = layout.setdefault(obj, {"npz_rows": [], "npz_views": [], **({"npz_extra": []} if extra else {})})
        meta["npz_rows"].append(i)
        meta["npz_views"].append(vid)
        if extra:
            meta["npz_extra"].append(data.metadata[i, 1:].astype(str).tolist())
        view_ids.append(vid)
        view_rows.append({"view_id": vid, "object_id": oid, "protocol": PROTOCOL, "elevation": None,
                          "azimuth": None, "lighting": lighting, "renderer": RENDERER})
    objects = [{"object_id": object_id(name, obj), "dataset": name, "name": obj,
                "category": categories.get(obj, "Unknown"), "mesh_uri": None, "valid": True, "source_meta": meta}
               for obj, meta in layout.items()]
    recons, scores = [], []
    for i, vid in enumerate(view_ids):
        for j, model in enumerate(models):
            rid = recon_id(vid, model, RELEASE)
            recons.append({"recon_id": rid, "view_id": vid, "object_id": view_rows[i]["object_id"], "model": model,
                           "model_version": RELEASE, "status": "ok"})
            scores.append({"recon_id": rid, "metric": metric, "metric_version": RELEASE,
                           "value": float(data.y[i, j]), "failed": False})
    model_rows = []
    pool = {spec.name: spec for spec in list_models()}  # a scout-written file names models of scout's pool
    for raw, model in zip(data.model_names, models):
        costs, inputs = None, ["rgb"]
        if raw in RELEASE_MODELS:
            costs = {"latency_s": RELEASE_MODELS[raw][1], "gpu_memory_gb": RELEASE_MODELS[raw][2]}
        elif raw in pool:  # its declared costs, so the deferral families have a cost per column
            costs, inputs = dict(pool[raw].declared_costs), list(pool[raw].inputs)
        model_rows.append({"model": model, "model_version": RELEASE, "kind": "viewpoint_dependent",
                           "inputs": inputs, "declared_costs": costs})
    spec = get_metric(metric)
    metric_row = {"metric": metric, "metric_version": RELEASE, "direction": spec.direction,
                  "worst_value": float(spec.worst_value), "registered_at": RELEASE_REGISTERED_AT,
                  "params": {"source": "SCOUT release: scores computed by the paper's code"}}
    params = dataset_row["params"]
    return {"datasets": [dataset_row], "objects": objects, "views": view_rows, "models": model_rows,
            "reconstructions": recons, "metrics": [metric_row], "scores": scores,
            "features": _feature_table(view_ids, data.embeddings, params["extractor"], params["extractor_version"])}


def import_npz(wh: Warehouse, path: str | Path, name: str, metric: str,
               categories_csv: str | Path | None = None) -> dict:
    """Import a released SCOUT .npz as dataset `name` holding `metric` scores; all or nothing (see module doc)."""
    check_safe_name(name, "dataset name")
    if metric not in IMPORT_METRICS:
        raise NpzImportError(f"unknown metric {metric!r} for a SCOUT data file; y_all holds one of "
                             f"{list(IMPORT_METRICS)}: pass it as --metric")
    path = Path(path)
    data = read_scout_npz(path, categories_csv)
    models = _warehouse_models(data.model_names, str(path))
    _check_values(data, metric, models, str(path))
    categories, category_warnings = (_categories(categories_csv, set(data.object_names.tolist()))
                                     if categories_csv else ({}, []))
    identity = {"metric": metric, "sha256": file_sha256(str(path)),
                "categories_sha256": file_sha256(str(categories_csv)) if categories_csv else None}
    _check_free(wh, name, identity)
    emb_hash = hashlib.sha256(np.ascontiguousarray(data.embeddings).tobytes()
                              + f"{data.embeddings.dtype.str}{data.embeddings.shape}".encode()).hexdigest()
    params = {**identity, "rows": len(data.y), "models": models, "model_names": list(data.model_names),
              "dtypes": {"y_all": data.y.dtype.str, "all_embeddings": data.embeddings.dtype.str,
                         "all_metadata": data.metadata.dtype.str},
              "metadata_columns": int(data.metadata.shape[1]) if data.metadata.ndim == 2 else None,
              "extractor": f"imported:{name}", "extractor_version": emb_hash[:16]}
    dataset_row = {"dataset": name, "source": "npz", "root_uri": path_to_uri(path), "params": params}
    added = wh.insert_many(_import_rows(name, data, metric, models, categories, dataset_row))
    with wh.connect() as con:
        create_wide_view(con, metric)
    hidden = _hidden_scores(wh, name, metric, len(data.y) * len(models))
    return {"dataset": name, "metric": metric, "metric_version": RELEASE, "rows": len(data.y),
            "objects": len(set(data.object_names.tolist())), "models": models, "extractor": params["extractor"],
            "extractor_version": params["extractor_version"], "added": added,
            "warnings": category_warnings + ([hidden] if hidden else [])}


def _dataset(wh: Warehouse, dataset: str) -> tuple[str, dict]:
    """(source, params) of a dataset, or an error listing the known ones."""
    rows = wh.rows("SELECT source, params FROM datasets WHERE dataset = ?", [dataset])
    if not rows:
        known = [r[0] for r in wh.rows("SELECT dataset FROM datasets ORDER BY dataset")]
        raise MissingResourceError(f"no dataset {dataset!r} in the warehouse; known: {known}")
    return rows[0][0], json.loads(rows[0][1]) if rows[0][1] else {}


def imported_rows(wh: Warehouse, dataset: str) -> dict[str, tuple[int, list[str]]]:
    """view_id -> (row in the imported file, metadata columns after column 0) of an imported dataset."""
    out = {}
    for (meta,) in wh.rows("SELECT source_meta FROM objects WHERE dataset = ?", [dataset]):
        meta = json.loads(meta)
        extras = meta.get("npz_extra") or [[]] * len(meta["npz_rows"])
        out.update({vid: (row, extra) for vid, row, extra in zip(meta["npz_views"], meta["npz_rows"], extras)})
    return out


def _view_info(wh: Warehouse, dataset: str) -> dict[str, tuple]:
    """view_id -> (object name, lighting, category, protocol, elevation, azimuth) of a dataset's views."""
    return {r[0]: r[1:] for r in wh.rows(
        "SELECT v.view_id, o.name, v.lighting, o.category, v.protocol, v.elevation, v.azimuth"
        " FROM views v JOIN objects o USING (object_id) WHERE o.dataset = ?", [dataset])}


def _imported_arrays(wh: Warehouse, dataset: str, params: dict, td: ScoreMatrix) -> tuple[np.ndarray, ...]:
    """(y, embeddings, metadata) of an imported dataset in file order with the file's dtypes."""
    layout, info = imported_rows(wh, dataset), _view_info(wh, dataset)
    rows = np.array([layout[v][0] for v in td.view_ids])
    if sorted(rows.tolist()) != list(range(params["rows"])):
        raise NpzImportError(f"dataset {dataset!r} holds scores and features for {len(rows)} of its "
                             f"{params['rows']} imported rows; re-import the file into a fresh --name")
    order = np.argsort(rows)
    views = td.view_ids[order]
    names = [released_name(info[v][0], info[v][1]) for v in views]
    dtypes = params["dtypes"]
    if params["metadata_columns"] is None:
        metadata = np.asarray(names, dtype=dtypes["all_metadata"])
    else:
        metadata = np.asarray([[n, *layout[v][1]] for n, v in zip(names, views)], dtype=dtypes["all_metadata"])
    return (td.S[order].astype(dtypes["y_all"]), td.X[order].astype(dtypes["all_embeddings"]), metadata)


def _fmt(value: float | None) -> str:
    return "" if value is None else format(value, "g")


def _pipeline_arrays(wh: Warehouse, dataset: str, td: ScoreMatrix) -> tuple[np.ndarray, ...]:
    """(y, embeddings, metadata n×6) of a pipeline dataset, rows sorted by object, lighting, protocol, angles."""
    info = _view_info(wh, dataset)

    def key(i: int) -> tuple:
        name, lighting, _, protocol, elevation, azimuth = info[td.view_ids[i]]
        return name, lighting, protocol, (elevation is None, elevation or 0.0), (azimuth is None, azimuth or 0.0)

    order = sorted(range(len(td.view_ids)), key=key)  # load_training_data gives view_id order: a stable tiebreak
    metadata = []
    for i in order:
        v = td.view_ids[i]
        name, lighting, category, protocol, elevation, azimuth = info[v]
        metadata.append([released_name(name, lighting), v, category or "Unknown", protocol, _fmt(elevation),
                         _fmt(azimuth)])
    return td.S[order].astype(np.float64), td.X[order].astype(np.float32), np.asarray(metadata, dtype=str)


def export_categories(wh: Warehouse, path: str | Path, dataset: str) -> Path:
    """The dataset's valid objects and their categories as the released `Model Name,Category` CSV, which
    `scout import npz --categories` reads (an imported file's rows otherwise get category "Unknown")."""
    _dataset(wh, dataset)  # an unknown dataset is an error naming the known ones
    rows = wh.rows("SELECT name, coalesce(category, 'Unknown') FROM objects WHERE dataset = ? AND valid ORDER BY name",
                   [dataset])
    path = Path(path)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["Model Name", "Category"])
        writer.writerows(rows)
    return path


def export_npz(wh: Warehouse, path: str | Path, dataset: str, metric: str, extractor: str | None = None) -> Path:
    """Write one dataset's `metric` scores and features as a SCOUT .npz (see the module doc for the layout)."""
    source, params = _dataset(wh, dataset)
    imported = source == "npz"
    if imported:
        if metric != params["metric"]:
            raise NpzImportError(f"dataset {dataset!r} was imported with {params['metric']!r} scores only; export "
                                 f"it with --metric {params['metric']}")
        hidden = _hidden_scores(wh, dataset, metric, params["rows"] * len(params["models"]))
        if hidden:
            raise NpzImportError(hidden)
        models, model_names = params["models"], params["model_names"]
    else:
        models = [r[0] for r in wh.rows(
            "SELECT DISTINCT model FROM score_long WHERE dataset = ? AND metric = ? AND kind = 'viewpoint_dependent'"
            " ORDER BY model", [dataset, metric])]
        if not models:
            raise NpzImportError(f"dataset {dataset!r} has no {metric} scores of viewpoint-dependent models; run "
                                 f"`scout reconstruct` and `scout score` first")
        model_names = models
    name, version = dataset_extractor(wh, dataset, extractor)
    td = load_training_data(wh, metric, name, version, dataset, models)
    y, embeddings, metadata = (_imported_arrays(wh, dataset, params, td) if imported
                               else _pipeline_arrays(wh, dataset, td))
    path = Path(path)
    write_scout_npz(path, ScoutNpz.from_arrays(y, embeddings, metadata, model_names, source=str(path)))
    return path
