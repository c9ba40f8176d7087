"""The released SCOUT `.npz` data format: read, validate and write.

Arrays (REFERENCE.md §0): `y_all` n×4 raw scores in model order Hunyuan3D, InstantMesh, TRELLIS,
TripoSR; `all_embeddings` n×d image features; `all_metadata` n (or n×m) strings whose column 0 is
the object name plus a lighting suffix (`_flash2`, `_surround2`, `_realistic`). scout may add an
optional `model_names` array (read back if present, ignored by the reference code). Files are read
without pickle, so `all_metadata` must be a string array, not an object array.
"""

from __future__ import annotations

import csv
import io
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scout.atomic import write_bytes_atomic
from scout.errors import InvalidInputError, MissingResourceError
from scout.routing.evaluation.splits import split_lighting

MODEL_NAMES = ("Hunyuan3D", "InstantMesh", "TRELLIS", "TripoSR")
REQUIRED = ("y_all", "all_embeddings", "all_metadata")


class NpzFormatError(InvalidInputError):
    """A SCOUT .npz file (or arrays meant for one) does not follow the released format."""


@dataclass(frozen=True)
class ScoutNpz:
    """The arrays of one SCOUT data file plus the per-row object and lighting parsed from the metadata."""

    y: np.ndarray
    embeddings: np.ndarray
    metadata: np.ndarray
    object_names: np.ndarray
    lightings: np.ndarray
    model_names: tuple[str, ...]

    @classmethod
    def from_arrays(cls, y: np.ndarray, embeddings: np.ndarray, metadata: np.ndarray,
                    model_names: Sequence[str] = MODEL_NAMES, source: str = "arrays",
                    categories_csv: str | Path | None = None) -> ScoutNpz:
        """Validate the three arrays and parse object names and lightings from metadata column 0."""
        arrays = {"y_all": np.asarray(y), "all_embeddings": np.asarray(embeddings),
                  "all_metadata": np.asarray(metadata), "model_names": np.asarray(model_names)}
        return _validated(arrays, source, categories_csv)


def _fail(source: str, array: str, problem: str, fix: str) -> NpzFormatError:
    """An error naming the file, the array, what is wrong and what to do."""
    return NpzFormatError(f"{source}: array {array!r} {problem}; {fix}")


def _names_column(metadata: np.ndarray) -> np.ndarray:
    """Column 0 of the metadata (the whole array when it is 1-D)."""
    return metadata if metadata.ndim == 1 else metadata[:, 0]


def read_category_rows(categories_csv: str | Path) -> list[tuple[int, str, str]]:
    """(data row, `Model Name`, `Category`) of a released categories CSV, rows numbered from 0 as pandas does."""
    path = Path(categories_csv)
    if not path.is_file():
        raise MissingResourceError(f"categories CSV {path} not found; pass the data's model_categories CSV")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or not {"Model Name", "Category"} <= set(reader.fieldnames):
            raise NpzFormatError(f"{path}: needs 'Model Name' and 'Category' columns (found {reader.fieldnames}); "
                                 f"use the released 'Model Name,Category' CSV")
        return [(i, row["Model Name"], row["Category"]) for i, row in enumerate(reader)]


def read_categories(categories_csv: str | Path) -> dict[str, str]:
    """`Model Name` → `Category` (names with or without lighting suffix); a name listed twice keeps its last row,
    as the release's dict(zip(names, categories)) does."""
    return {name: category for _, name, category in read_category_rows(categories_csv)}


def row_categories(names: Sequence[str] | np.ndarray, categories: Mapping[str, str]) -> np.ndarray:
    """Per row the category of its name (exact name first, then the object without lighting suffix)."""
    by_object = {split_lighting(k)[0]: v for k, v in categories.items()}
    out = [categories.get(str(n), by_object.get(split_lighting(str(n))[0])) for n in names]
    missing = sorted({str(n) for n, c in zip(names, out) if c is None})
    if missing:
        raise NpzFormatError(f"{len(missing)} names have no category (first: {missing[:10]}); add them to the "
                             f"categories CSV or drop their rows")
    return np.array(out)


def _check_shapes(arrays: Mapping[str, np.ndarray], source: str, n_models: int) -> None:
    """Dimensions, dtypes and row counts of the three arrays."""
    y, emb, meta = arrays["y_all"], arrays["all_embeddings"], arrays["all_metadata"]
    if y.ndim != 2 or y.shape[1] != n_models or not np.issubdtype(y.dtype, np.number):
        raise _fail(source, "y_all", f"has shape {y.shape} and dtype {y.dtype}",
                    f"store an n×{n_models} numeric matrix of raw scores in model order")
    n = y.shape[0]
    if n == 0:
        raise _fail(source, "y_all", "has no rows", "store at least one scored image")
    if emb.ndim != 2 or emb.shape[0] != n or emb.shape[1] == 0 or not np.issubdtype(emb.dtype, np.number):
        raise _fail(source, "all_embeddings", f"has shape {emb.shape} and dtype {emb.dtype}",
                    f"store an {n}×d numeric matrix, one feature row per y_all row")
    if meta.ndim not in (1, 2) or meta.shape[0] != n or (meta.ndim == 2 and meta.shape[1] == 0):
        raise _fail(source, "all_metadata", f"has shape {meta.shape}",
                    f"store {n} rows whose column 0 is the object name with its lighting suffix")
    if meta.dtype.kind not in "US":
        raise _fail(source, "all_metadata", f"has dtype {meta.dtype}",
                    "store it as a string array (np.asarray(metadata).astype(str))")


def _check_values(y: np.ndarray, emb: np.ndarray, names: np.ndarray, source: str) -> None:
    """Finite scores and features, non-empty object names."""
    bad = np.flatnonzero(~np.isfinite(y).all(axis=1))
    if len(bad):
        raise _fail(source, "y_all", f"has NaN or inf scores in {len(bad)} rows (first: rows {bad[:5].tolist()}, "
                    f"objects {names[bad[:5]].tolist()})", "score failed reconstructions with the metric's worst "
                    "value instead of NaN")
    bad = np.flatnonzero(~np.isfinite(emb).all(axis=1))
    if len(bad):
        raise _fail(source, "all_embeddings", f"has NaN or inf in rows {bad[:5].tolist()}",
                    "recompute those image features")
    empty = np.flatnonzero(np.char.str_len(names) == 0)
    if len(empty):
        raise _fail(source, "all_metadata", f"has empty object names in rows {empty[:5].tolist()}",
                    "put the object name (with lighting suffix) in column 0")


def _validated(arrays: Mapping[str, np.ndarray], source: str, categories_csv: str | Path | None) -> ScoutNpz:
    """Check every rule of the format and build the ScoutNpz."""
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise _fail(source, missing[0], f"is missing (present: {sorted(arrays)})",
                    f"the file needs all of {list(REQUIRED)}")
    model_names = tuple(str(m) for m in arrays.get("model_names", np.asarray(MODEL_NAMES)))
    _check_shapes(arrays, source, len(model_names))
    y, emb, meta = arrays["y_all"], arrays["all_embeddings"], arrays["all_metadata"]
    names = _names_column(meta).astype(str)
    _check_values(y, emb, names, source)
    parsed = [split_lighting(n) for n in names]
    objects = np.array([p[0] for p in parsed])
    lightings = np.array([p[1] for p in parsed])
    if categories_csv is not None:
        known = {split_lighting(k)[0] for k in read_categories(categories_csv)}
        unknown = sorted(set(objects.tolist()) - known)
        if unknown:
            raise _fail(source, "all_metadata", f"names {len(unknown)} objects absent from {categories_csv} "
                        f"(first: {unknown[:10]})", "add them to the categories CSV or drop their rows")
    return ScoutNpz(y, emb, meta, objects, lightings, model_names)


def read_scout_npz(path: str | Path, categories_csv: str | Path | None = None) -> ScoutNpz:
    """Load and validate a released SCOUT .npz (no pickle); optionally check objects against a categories CSV."""
    path = Path(path)
    if not path.is_file():
        raise MissingResourceError(f"SCOUT data file {path} not found; download the release's .npz or export one")
    if not zipfile.is_zipfile(path):
        raise NpzFormatError(f"{path}: not a readable .npz (zip) archive; re-export the file with np.savez")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except ValueError as err:  # object arrays need pickle, which we refuse for loaded artifacts
        raise NpzFormatError(f"{path}: holds an object (pickled) array ({err}); re-save the metadata as a string "
                             f"array with a trusted script") from err
    except (zipfile.BadZipFile, OSError, EOFError) as err:
        raise NpzFormatError(f"{path}: not a readable .npz archive ({err}); re-export the file") from err
    return _validated(arrays, str(path), categories_csv)


def write_scout_npz(path: str | Path, data: ScoutNpz) -> None:
    """Write `data` in the released format (plus `model_names`), zip-compressed (np.load reads either), atomically:
    temp file, fsync, rename."""
    path = Path(path)
    checked = ScoutNpz.from_arrays(data.y, data.embeddings, data.metadata, data.model_names, source=str(path))
    if not path.parent.is_dir():
        raise MissingResourceError(f"directory {path.parent} does not exist; create it before writing {path.name}")
    buffer = io.BytesIO()
    np.savez_compressed(buffer, y_all=checked.y, all_embeddings=checked.embeddings, all_metadata=checked.metadata,
                        model_names=np.asarray(checked.model_names))
    write_bytes_atomic(path, buffer.getvalue())
