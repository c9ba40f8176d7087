"""Stage `catalog`: read a dataset source into validated object rows (cheap; runs in the CLI process)."""

from __future__ import annotations

from pathlib import Path

from flows.checks import check_catalog_options
from schemas.rows import DatasetRow
from scout.errors import InvalidInputError
from scout.ids import check_safe_name
from tasks.catalog import meshes_unchanged, read_objects
from warehouse import Warehouse
from warehouse.lookups import dataset_record, object_files
from warehouse.replace import changed_objects, replace_objects

BUILTIN_OBJECTS = 24  # the default size of a builtin dataset


def builtin_is_current(wh: Warehouse, dataset: str, n_objects: int, seed: int) -> bool:
    """Whether ``dataset`` already holds builtin objects 0..n-1 of this seed and generator version, with their
    mesh files unchanged on disk (sha256). Exact shortcut: the set is a pure function of (version, seed, index),
    so regenerating it (about a second of CPU per object) would write the same bytes."""
    from scout.catalog.builtin import BUILTIN_VERSION

    current = [(uri, sha, meta.get("index")) for uri, sha, meta in object_files(wh, dataset)
               if meta.get("generator_version") == BUILTIN_VERSION and meta.get("seed") == seed]
    return (set(range(n_objects)) <= {index for _, _, index in current}
            and meshes_unchanged([(uri, sha) for uri, sha, _ in current]))


def _replaced_line(name: str, dropped: dict[str, int]) -> str:
    if not dropped:
        return f"{name}: its file or units changed; row replaced"
    counts = ", ".join(f"{n} {table}" for table, n in dropped.items())
    return f"{name}: its mesh changed; row replaced and the old mesh's {counts} dropped (the stages recompute them)"


def add_dataset(wh: Warehouse, source: str, path: Path | None = None, name: str | None = None,
                objects: int | None = None, seed: int = 0, limit: int | None = None,
                units: str | None = None) -> dict:
    """Register a dataset and insert its object rows; re-adding the same source adds only new objects, and an
    object whose mesh file, units or validity changed replaces its row (dropping rows derived from its old mesh)."""
    check_catalog_options(source, objects, limit, units)
    dataset = check_safe_name(name or source, "dataset name")
    existing = dataset_record(wh, dataset)
    root_uri = Path(path).resolve().as_uri() if path else None
    if existing and (existing["source"] != source or (root_uri and existing["root_uri"] not in (None, root_uri))):
        raise InvalidInputError(f"dataset {dataset!r} already exists with source {existing['source']} at "
                                f"{existing['root_uri']}; choose another --name")
    kwargs: dict = {"dataset": dataset}
    if source == "builtin":
        stored_seed = existing["params"].get("seed", seed) if existing else seed
        if stored_seed != seed:  # object ids do not hold the seed: another seed is another dataset
            raise InvalidInputError(f"dataset {dataset!r} holds builtin objects of seed {stored_seed}, not {seed}; "
                                    "give this seed its own dataset name (--name)")
        n = BUILTIN_OBJECTS if objects is None else objects
        if builtin_is_current(wh, dataset, n, seed):
            return {"dataset": dataset, "objects": n, "added": 0, "invalid": [], "replaced": []}
        kwargs.update(out_dir=wh.artifacts_dir / "meshes" / dataset, n_objects=n, seed=seed)
    else:
        if limit is not None:
            kwargs["limit"] = limit
        if units is not None:
            kwargs["units"] = units
    rows = read_objects(source, path, **kwargs)
    if source == "builtin" and limit is not None:
        rows = rows[:limit]
    params = {"seed": seed, "objects": objects, "limit": limit, **({"units": units} if units else {})}
    wh.insert("datasets", [DatasetRow(dataset=dataset, source=source, root_uri=root_uri, params=params)])
    replaced = replace_objects(wh, changed_objects(wh, rows))
    added = wh.insert("objects", rows)
    invalid = [f"{r.name}: {r.error}" for r in rows if not r.valid]
    return {"dataset": dataset, "objects": len(rows), "added": added, "invalid": invalid,
            "replaced": [_replaced_line(n, d) for n, d in replaced.items()]}
