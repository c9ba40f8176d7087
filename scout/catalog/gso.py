"""Google Scanned Objects: one unzipped Fuel folder per object (REFERENCE D.1).

Layout read, per object ``<root>/<name>/``::

    meshes/model.obj                 single textured mesh, metres, z-up
    materials/textures/texture.png   its texture (the MTL names ``texture.png`` relative to meshes/,
                                     where it is not, so the texture is attached explicitly)
    metadata.pbtxt                   protobuf text; ``categories { first: "..." }`` is read
    model.config / model.sdf         only used to recognise an object folder

``root`` may also be one object folder. Category precedence: the SCOUT release map
(``data/gso_categories.csv``), so tag smoothing groups objects as the paper did; then the first
``categories { first }`` of metadata.pbtxt for names the map lacks; then "Unknown".
``source_meta["category_source"]`` says which one applied.
"""

from __future__ import annotations

import codecs
import re
from pathlib import Path

from scout.catalog.categories import UNKNOWN, gso_category_map
from scout.catalog.record import ObjectRecord
from scout.catalog.validate import check_limit, record_from_disk
from scout.errors import InvalidInputError, MissingResourceError

_MARKERS = ("model.config", "model.sdf", "metadata.pbtxt", "meshes")

# Protobuf text tokens: a quoted string (with escapes), a brace or colon, a comment, or a bare word.
_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|\'(?:[^\'\\]|\\.)*\'|[{}<>:]|#[^\n]*|[^\s{}<>:"\'#]+')


def parse_pbtxt(text: str) -> list[tuple[str, str]]:
    """Scalar fields of a protobuf text message as (dotted path, value) pairs, in file order.

    A small hand-written parser (no .proto schema is available): ``categories { first: "Shoe" }``
    gives ``("categories.first", "Shoe")``. Strings are unescaped as protobuf text escapes bytes
    (C escapes, octal UTF-8). Raises ValueError on unbalanced braces.
    """
    fields: list[tuple[str, str]] = []
    stack: list[str] = []
    key: str | None = None
    for token in _TOKEN.findall(text):
        if token.startswith("#") or token == ":":
            continue
        if token in "{<":
            stack.append(key or "")
            key = None
        elif token in "}>":
            if not stack:
                raise ValueError("unbalanced '}' in protobuf text")
            stack.pop()
        elif key is None:
            key = token
        else:
            value = token
            if token[0] in "\"'":
                value = codecs.escape_decode(token[1:-1].encode("utf-8"))[0].decode("utf-8", "replace")
            fields.append((".".join([*stack, key]), value))
            key = None
    if stack:
        raise ValueError(f"unclosed block {'.'.join(stack)!r} in protobuf text")
    return fields


def read_metadata(folder: Path) -> dict:
    """Categories and licence from ``folder/metadata.pbtxt`` (empty when absent; an error note when unparsable)."""
    path = folder / "metadata.pbtxt"
    if not path.is_file():
        return {}
    try:
        fields = parse_pbtxt(path.read_text(encoding="utf-8", errors="replace"))
    except ValueError as exc:
        return {"metadata_error": f"{path}: {exc}"}
    meta: dict = {"metadata_categories": [v for k, v in fields if k == "categories.first"]}
    licence = [v for k, v in fields if k == "license"]
    if licence:
        meta["license"] = licence[0]
    return meta


def _is_object_folder(path: Path) -> bool:
    return any((path / marker).exists() for marker in _MARKERS)


def gso_records(root: Path, dataset: str = "gso", limit: int | None = None) -> list[ObjectRecord]:
    """Validated records of every GSO object folder under ``root`` (sorted by name)."""
    root = Path(root)
    if not root.is_dir():
        raise MissingResourceError(f"GSO root {root} is not a folder; expected <root>/<name>/meshes/model.obj")
    folders = [root] if _is_object_folder(root) else sorted(
        p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".") and _is_object_folder(p))
    if not folders:
        raise InvalidInputError(f"no GSO object folders under {root}; expected <root>/<name>/meshes/model.obj "
                                "with metadata.pbtxt and materials/textures/texture.png")
    category_map = gso_category_map()
    records = []
    for folder in folders[:check_limit(limit)]:
        meta = {"layout": "gso", "folder": str(folder.resolve()), **read_metadata(folder)}
        if folder.name in category_map:
            category, meta["category_source"] = category_map[folder.name], "scout-map"
        elif meta.get("metadata_categories"):
            category, meta["category_source"] = meta["metadata_categories"][0], "metadata.pbtxt"
        else:
            category, meta["category_source"] = UNKNOWN, "none"
        records.append(record_from_disk(dataset, folder.name, category, folder / "meshes" / "model.obj",
                                        "m", folder / "materials" / "textures" / "texture.png", meta))
    return records
