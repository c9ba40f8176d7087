"""Category maps: object names to the categories the paper's tag smoothing groups by.

Package data under ``scout/catalog/data/`` (copied from the public SCOUT release, so nothing outside
the installed package is read at run time):
- ``gso_categories.csv`` (``Model Name,Category``, 1,033 rows, verbatim; three names appear twice
  with different categories, and the first row wins);
- ``ycb_categories.csv`` (``ycb_id,category,source``). Its rows are the release's map with the image-style
  suffixes ``_flash2/_surround2/_realistic`` stripped, plus derived rows for YCB ids the release
  lacks. Each derived row's ``source`` says which YCB object-set group or sibling it follows.
"""

from __future__ import annotations

import csv
import re
from functools import lru_cache
from importlib.resources import files
from pathlib import Path

from scout.errors import InvalidInputError

UNKNOWN = "Unknown"
_YCB_FAMILY = re.compile(r"^(\d{3})")


def _data_rows(filename: str) -> list[dict[str, str]]:
    text = files("scout.catalog").joinpath("data", filename).read_text(encoding="utf-8")
    return list(csv.DictReader(text.splitlines()))


@lru_cache(maxsize=1)
def ycb_category_map() -> dict[str, tuple[str, str]]:
    """YCB id -> (category, source of that category)."""
    return {row["ycb_id"]: (row["category"], row["source"]) for row in _data_rows("ycb_categories.csv")}


@lru_cache(maxsize=1)
def gso_category_map() -> dict[str, str]:
    """GSO model name -> SCOUT category (first row wins where the release lists a name twice)."""
    mapping: dict[str, str] = {}
    for row in _data_rows("gso_categories.csv"):
        mapping.setdefault(row["Model Name"], row["Category"])
    return mapping


def ycb_category(ycb_id: str) -> tuple[str, str]:
    """(category, source) of a YCB id. An id outside the map takes the category of its
    numbered family (``063-c_marbles`` follows ``063-b_marbles``; ``027-skillet`` follows
    ``027_skillet``), and failing that it is Unknown."""
    mapping = ycb_category_map()
    if ycb_id in mapping:
        return mapping[ycb_id]
    family = _YCB_FAMILY.match(ycb_id)
    if family:
        for known, (category, _) in sorted(mapping.items()):
            if known.startswith(family.group(1)):
                return category, f"derived: same object family {family.group(1)} as {known}"
    return UNKNOWN, "none"


def read_category_csv(path: Path) -> dict[str, str]:
    """A user's ``name,category`` CSV as a dict; raises InvalidInputError when the columns are wrong."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or not {"name", "category"} <= set(reader.fieldnames):
            raise InvalidInputError(
                f"{path} must be a CSV with a header row naming the columns 'name' and 'category' "
                f"(found {reader.fieldnames})")
        return {row["name"].strip(): row["category"].strip() for row in reader if row["name"]}
