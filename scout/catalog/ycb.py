"""The YCB object and model set as extracted from its archives (REFERENCE D.2).

Layout read, per object ``<root>/<id>/`` (e.g. ``002_master_chef_can``)::

    google_16k/textured.obj + texture_map.png   (google archives)
    poisson/textured.obj    + textured.png      (berkeley_processed; note the other texture name)
    tsdf/textured.obj       + textured.png      (berkeley_processed)

Metres, z-up, scan frame (load_object_mesh centres it). ``mesh_type="auto"`` takes the first of
google_16k, poisson, tsdf whose textured.obj exists. An object folder is a subfolder named like a YCB
id (``NNN_name``/``NNN-x_name``) or holding one of those mesh folders.
"""

from __future__ import annotations

import re
from pathlib import Path

from scout.catalog.categories import ycb_category
from scout.catalog.record import ObjectRecord
from scout.catalog.validate import check_limit, record_from_disk
from scout.errors import InvalidInputError, MissingResourceError

# mesh type -> (mesh file, texture file) inside <id>/<mesh type>/
MESH_TYPES: dict[str, tuple[str, str]] = {
    "google_16k": ("textured.obj", "texture_map.png"),
    "poisson": ("textured.obj", "textured.png"),
    "tsdf": ("textured.obj", "textured.png"),
}
_YCB_ID = re.compile(r"^\d{3}(-[a-z])?[_-]")


def ycb_mesh_files(folder: Path, mesh_type: str) -> tuple[Path, Path, str]:
    """(mesh, texture, mesh type used) of one object folder; "auto" picks the first type present."""
    if mesh_type == "auto":
        present = [t for t, (mesh, _) in MESH_TYPES.items() if (folder / t / mesh).is_file()]
        mesh_type = present[0] if present else "google_16k"  # none present: report the preferred one missing
    mesh, texture = MESH_TYPES[mesh_type]
    return folder / mesh_type / mesh, folder / mesh_type / texture, mesh_type


def _is_object_folder(path: Path) -> bool:
    return bool(_YCB_ID.match(path.name)) or any((path / t).is_dir() for t in MESH_TYPES)


def ycb_records(root: Path, dataset: str = "ycb", mesh_type: str = "google_16k",
                limit: int | None = None) -> list[ObjectRecord]:
    """Validated records of every YCB object folder under ``root`` (sorted by id)."""
    if mesh_type != "auto" and mesh_type not in MESH_TYPES:
        raise InvalidInputError(f"unknown YCB mesh_type {mesh_type!r}; use one of {[*MESH_TYPES, 'auto']}")
    root = Path(root)
    if not root.is_dir():
        raise MissingResourceError(f"YCB root {root} is not a folder; expected <root>/<id>/google_16k/textured.obj")
    folders = sorted(p for p in root.iterdir() if p.is_dir() and _is_object_folder(p))
    if not folders:
        raise InvalidInputError(f"no YCB object folders under {root}; expected <root>/<id>/google_16k/textured.obj "
                                "(+ texture_map.png) or <id>/poisson|tsdf/textured.obj (+ textured.png)")
    records = []
    for folder in folders[:check_limit(limit)]:
        mesh, texture, used = ycb_mesh_files(folder, mesh_type)
        category, category_source = ycb_category(folder.name)
        meta = {"layout": "ycb", "mesh_type": used, "category_source": category_source}
        if mesh_type == "auto" and not mesh.is_file():
            meta["tried"] = [f"{t}/{m}" for t, (m, _) in MESH_TYPES.items()]
        records.append(record_from_disk(dataset, folder.name, category, mesh, "m", texture, meta))
    return records
