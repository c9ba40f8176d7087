"""Stage `catalog`: read a dataset source into validated object rows (cheap; runs in the CLI process)."""

from __future__ import annotations

from pathlib import Path

from scout.catalog.record import ObjectRecord
from scout.ids import check_safe_name
from warehouse import Warehouse


def add_dataset(wh: Warehouse, source: str, path: Path | None = None, name: str | None = None,
                objects: int | None = None, seed: int = 0, limit: int | None = None) -> dict:
    """Register a dataset and insert its object rows; re-adding the same source adds only new objects."""
    from scout.catalog.sources import load_source

    dataset = check_safe_name(name or source, "dataset name")
    existing = wh.rows("SELECT source, root_uri FROM datasets WHERE dataset = ?", [dataset])
    root_uri = Path(path).resolve().as_uri() if path else None
    if existing and (existing[0][0] != source or (root_uri and existing[0][1] not in (None, root_uri))):
        raise ValueError(f"dataset {dataset!r} already exists with source {existing[0][0]} at {existing[0][1]};"
                         " choose another --name")
    kwargs: dict = {"dataset": dataset}
    if source == "builtin":
        kwargs.update(out_dir=wh.artifacts_dir / "meshes" / dataset, n_objects=objects or 24, seed=seed)
    elif limit is not None:
        kwargs["limit"] = limit
    records: list[ObjectRecord] = load_source(source, path, **kwargs)
    if source == "builtin" and limit is not None:
        records = records[:limit]
    params = {"seed": seed, "objects": objects, "limit": limit}
    wh.insert("datasets", [{"dataset": dataset, "source": source, "root_uri": root_uri, "params": params}])
    added = wh.insert("objects", [r.to_row() for r in records])
    invalid = [f"{r.name}: {r.error}" for r in records if not r.valid]
    return {"dataset": dataset, "objects": len(records), "added": added, "invalid": invalid}
