"""Trained-router artifacts: a directory with ``router.json``, ``arrays.safetensors`` and ``manifest.json`` (the
sha256 of every file, checked on load with every field of router.json: artifact_checks.py); loading never unpickles.

router.json holds the schema tag, the router name, version and settings (every value, and the metric,
profile and overrides they came from), the model list (name, kind, costs) in column order, the score
direction and metric, the feature extractor (name, version, dim), the training-data fingerprint, the
scout version, the router's JSON state and the sha256 of the arrays file. A hash mismatch (tampered), an unknown schema or router, a version
mismatch or missing arrays (foreign) raise ArtifactError. Writes go to a temporary directory that
is fsynced and renamed into place, so a crash never leaves a half-written artifact under the name.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load_file, save_file

import scout
from scout.atomic import fsync_dir, pid_alive
from scout.errors import ArtifactError
from scout.ids import file_sha256
from scout.routing.base import Router
from scout.routing.learners.memo import content_digest
from scout.routing.registry import UnknownRouterError, router_class
from scout.routing.runtime.artifact_checks import check_arrays, validate_document, verify_manifest, write_manifest

SCHEMA = "scout.router-artifact"
SCHEMA_VERSION = 2  # 2: manifest.json hashes the whole artifact
ROUTER_JSON = "router.json"
ARRAYS_FILE = "arrays.safetensors"


@dataclass(frozen=True)
class ArtifactMeta:
    """What the router was trained on: features, metric, model costs and the training-data fingerprint."""

    feature_extractor: str
    feature_extractor_version: str
    feature_dim: int | None = None
    metric: str | None = None
    model_costs: dict[str, dict[str, float]] = field(default_factory=dict)
    training_fingerprint: str = ""
    notes: dict[str, Any] = field(default_factory=dict)
    feature_inputs: list[str] | None = None  # what the extractor read in training (rgb, mask, depth, elevation)


@dataclass(frozen=True)
class LoadedRouter:
    """A router read back from disk with its metadata."""

    router: Router
    meta: ArtifactMeta
    path: Path

    @property
    def settings(self) -> dict[str, Any]:
        """The settings the router was trained with (values, metric, profile, overrides), for a run row."""
        return self.router.settings_record()


def data_fingerprint(*arrays: np.ndarray) -> str:
    """sha256 over the shapes, dtypes and bytes of the training arrays (features, scores, object ids...)."""
    return content_digest(*arrays, algorithm="sha256")


def save_router(router: Router, path: str | Path, meta: ArtifactMeta, overwrite: bool = False) -> Path:
    """Write ``router`` as an artifact directory at ``path`` and return it."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise ArtifactError(f"{path} already exists; pass overwrite=True or choose another path")
    state, arrays = router.state()
    _remove_stale_temporaries(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    arrays_path = tmp / ARRAYS_FILE
    save_file({key: np.ascontiguousarray(val) for key, val in arrays.items()}, str(arrays_path))
    document = {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "scout_version": scout.__version__,
        "router": {"name": router.name, "version": router.version, "params": router.params,
                   "settings": router.settings_record()},
        "models": [{"name": c.name, "kind": c.kind, "costs": meta.model_costs.get(c.name, {})}
                   for c in router.columns],
        "higher_is_better": router.higher_is_better,
        "meta": asdict(meta),
        "state": state,
        "arrays_file": ARRAYS_FILE,
        "arrays_sha256": file_sha256(str(arrays_path)),
    }
    try:
        text = json.dumps(document, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ArtifactError(f"cannot write {path}: the router state or metadata holds a value JSON cannot store "
                            f"({exc}); model costs and hyper-parameters must be finite numbers, strings or lists") \
            from exc
    with open(tmp / ROUTER_JSON, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    with open(arrays_path, "rb+") as fh:
        os.fsync(fh.fileno())
    write_manifest(tmp)  # last: it hashes every file written above
    fsync_dir(tmp)
    if path.exists():
        old = path.parent / f".{path.name}.old-{os.getpid()}"
        path.rename(old)
        tmp.rename(path)
        shutil.rmtree(old)
    else:
        tmp.rename(path)
    fsync_dir(path.parent)
    return path


def _remove_stale_temporaries(path: Path) -> None:
    """Drop the temporary folders a save of ``path`` killed mid-way left behind (their process is gone)."""
    for stale in path.parent.glob(f".{path.name}.*-*"):
        kind, _, pid = stale.name.rpartition("-")
        if kind.endswith((".tmp", ".old")) and pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)


def _read_document(path: Path) -> dict[str, Any]:
    doc_path = path / ROUTER_JSON
    if not doc_path.is_file():
        raise ArtifactError(f"{path} is not a router artifact: {ROUTER_JSON} is missing")
    try:
        document = json.loads(doc_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtifactError(f"{doc_path} is not valid JSON ({exc}); the artifact is damaged, retrain or restore it") \
            from exc
    if not isinstance(document, dict) or document.get("schema") != SCHEMA:
        raise ArtifactError(f"{doc_path} is not a scout router artifact (schema {document.get('schema')!r}, "
                            f"expected {SCHEMA!r})" if isinstance(document, dict) else f"{doc_path} is not an object")
    if document.get("schema_version") != SCHEMA_VERSION:
        raise ArtifactError(f"{doc_path} has artifact schema version {document.get('schema_version')!r}; this scout "
                            f"({scout.__version__}) reads version {SCHEMA_VERSION}")
    return document


def load_router(path: str | Path) -> LoadedRouter:
    """Read an artifact directory written by save_router; tampered or foreign artifacts raise ArtifactError."""
    path = Path(path)
    document = _read_document(path)
    verify_manifest(path, (ROUTER_JSON, ARRAYS_FILE))
    checked = validate_document(document, path / ROUTER_JSON)
    if checked.arrays_file != ARRAYS_FILE:
        raise ArtifactError(f"{path}: arrays file {checked.arrays_file!r} is not {ARRAYS_FILE!r}")
    arrays_path, state = path / ARRAYS_FILE, document["state"]
    try:
        meta = ArtifactMeta(**document["meta"])
    except TypeError as exc:  # a field this scout does not know (validate_document passed the known ones)
        raise ArtifactError(f"{path / ROUTER_JSON}: meta {exc}; it was written by another scout version") from None
    actual_hash = file_sha256(str(arrays_path))
    if actual_hash != checked.arrays_sha256:
        raise ArtifactError(f"{arrays_path} has sha256 {actual_hash[:16]}..., but router.json records "
                            f"{checked.arrays_sha256[:16]}...: the artifact was modified; retrain or restore it")
    try:
        cls = router_class(str(state.get("router")))
    except UnknownRouterError as exc:
        raise ArtifactError(f"{path}: {exc}") from exc
    try:
        arrays = load_file(str(arrays_path))
    except Exception as exc:  # safetensors raises its own error types for malformed files
        raise ArtifactError(f"{arrays_path} is not a readable safetensors file: {exc}") from exc
    router = cls.from_state(state, arrays)
    listed = [(m.name, m.kind) for m in checked.models]
    if listed != [(c.name, c.kind) for c in router.columns]:
        raise ArtifactError(f"{path}: the model list in router.json {listed} does not match the router state")
    check_arrays(router, arrays, checked.meta, path)
    return LoadedRouter(router=router, meta=meta, path=path)
