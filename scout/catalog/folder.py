"""Any folder of mesh files as a dataset: one object per file, named by the file stem.

Layout read: ``<root>/<name>.{obj,ply,stl,glb,gltf,off}`` (top level only) and an optional
``<root>/categories.csv`` with columns ``name,category``. Textures come from the file itself (an
OBJ's MTL, a GLB's embedded images). ``units`` is the unit of every file's coordinates.
Names are file stems. Two files that share a stem are named by their whole file name (``mug.obj``,
``mug.ply``). A stem that is not a safe path component (``my mesh``) gives an invalid record named
``unsafe-<hash>`` that keeps the original in ``source_meta["unsafe_name"]``. The loader does not raise.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from scout.catalog.categories import UNKNOWN, read_category_csv
from scout.catalog.mesh_io import UNIT_TO_METRES
from scout.catalog.record import ObjectRecord
from scout.catalog.validate import check_limit, record_from_disk
from scout.errors import InvalidInputError, MissingResourceError

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")


def folder_records(root: Path, dataset: str, units: str = "m", limit: int | None = None) -> list[ObjectRecord]:
    """Validated records of every mesh file directly in ``root`` (sorted by file name)."""
    root = Path(root)
    if not root.is_dir():
        raise MissingResourceError(f"mesh folder {root} is not a folder; expected <root>/<name>.obj|.ply|... files")
    if units not in UNIT_TO_METRES:
        raise InvalidInputError(f"unknown units {units!r} for {root}; use one of {sorted(UNIT_TO_METRES)}")
    files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise InvalidInputError(f"no mesh files in {root}; expected files ending in {', '.join(MESH_SUFFIXES)}")
    csv_path = root / "categories.csv"
    categories = read_category_csv(csv_path) if csv_path.is_file() else {}
    stems = Counter(p.stem for p in files)
    records = []
    for path in files[:check_limit(limit)]:
        name = path.stem if stems[path.stem] == 1 else path.name
        category = categories.get(name, categories.get(path.stem))
        meta = {"layout": "folder", "file": path.name, "category_source": "categories.csv" if category else "none"}
        records.append(record_from_disk(dataset, name, category or UNKNOWN, path, units, None, meta))
    return records
