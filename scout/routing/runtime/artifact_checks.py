"""What a router artifact must be to load: every file matching its manifest, every field of router.json valid.

``manifest.json`` lists the sha256 of every file of the artifact (router.json and the arrays included) and one
``artifact_sha256`` over them. It is signed by nothing. It catches corruption, truncated or partial copies, an
edit of any one file (a hand-edited cost in router.json, as well as changed arrays) and files mixed from two
artifacts; it does not stop someone who edits a file and rewrites the manifest too (that needs the
``artifact_sha256`` kept somewhere they cannot write, or a signature). So router.json is also validated field by
field on every load: even a consistently re-hashed artifact cannot carry a negative or non-finite cost, an unsafe
name, a model list that disagrees with its costs, or arrays whose shapes do not fit the features.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from scout.errors import ArtifactError, UnsafeNameError
from scout.ids import check_model_name, check_safe_name, file_sha256

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "scout.router-artifact-manifest"
_SHA256 = r"^[0-9a-f]{64}$"


def _model_name(value: str) -> str:
    return check_model_name(value)


def _cost(value: float) -> float:
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"a cost must be finite and >= 0, got {value}")
    return value


ModelName = Annotated[str, AfterValidator(_model_name)]
CostName = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.@+\-]{0,127}$")]
Cost = Annotated[float, AfterValidator(_cost)]
ExtractorName = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.:@+,\[\]\-]{0,127}$")]  # handcrafted[rgb,mask]
Costs = dict[CostName, Cost]


class ModelEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: ModelName
    kind: Literal["viewpoint_dependent", "view_invariant"]
    costs: Costs = {}


class MetaDocument(BaseModel):
    """router.json's ``meta``; fields other parts of scout add are kept and checked by their readers."""

    model_config = ConfigDict(extra="allow")

    feature_extractor: ExtractorName
    feature_extractor_version: Annotated[str, Field(min_length=1, max_length=128)]
    feature_dim: Annotated[int, Field(gt=0)] | None = None
    metric: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")] | None = None
    model_costs: dict[ModelName, Costs] = {}
    training_fingerprint: str = ""
    notes: dict[str, Any] = {}


RouterName = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9:._-]{0,127}$")]


class SettingsRecord(BaseModel):
    """router.json's ``router.settings``: the values a router was trained with and where they came from."""

    model_config = ConfigDict(extra="forbid")

    router: RouterName
    version: Annotated[str, Field(min_length=1, max_length=64)]
    values: dict[str, Any]
    metric: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")] | None = None
    profile: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")] | None = None
    overrides: dict[str, Any] = {}


class RouterEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: RouterName
    version: Annotated[str, Field(min_length=1, max_length=64)]
    params: dict[str, Any]
    settings: SettingsRecord | None = None  # absent in artifacts written before router settings existed


class ArtifactDocument(BaseModel):
    """The whole router.json (``schema``/``schema_version`` are checked before, with their own messages)."""

    model_config = ConfigDict(extra="allow")

    scout_version: str
    router: RouterEntry
    models: Annotated[list[ModelEntry], Field(min_length=1)]
    higher_is_better: bool
    meta: MetaDocument
    state: dict[str, Any]
    arrays_file: str
    arrays_sha256: Annotated[str, Field(pattern=_SHA256)]

    @model_validator(mode="after")
    def _consistent(self) -> ArtifactDocument:
        names = [m.name for m in self.models]
        if len(set(names)) != len(names):
            raise ValueError(f"models {names} name a model twice")
        for m in self.models:
            if m.costs != self.meta.model_costs.get(m.name, {}):
                raise ValueError(f"model {m.name!r} costs {m.costs} differ from meta.model_costs "
                                 f"{self.meta.model_costs.get(m.name, {})}")
        unknown = sorted(set(self.meta.model_costs) - set(names))
        if unknown:
            raise ValueError(f"meta.model_costs names models {unknown} that are not in the model list")
        return self


def validate_document(document: dict[str, Any], where: Path) -> ArtifactDocument:
    """The parsed router.json, or an ArtifactError naming the first bad field."""
    try:
        return ArtifactDocument.model_validate(document)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = ".".join(str(p) for p in first["loc"]) or "document"
        kind = "lacks required field" if first["type"] == "missing" else "has an invalid field"
        raise ArtifactError(f"{where} {kind} {field!r}: {first['msg']}; it was not written by save_router "
                            "(or was edited): retrain or restore it") from None


def check_arrays(router: Any, arrays: dict[str, np.ndarray], meta: MetaDocument, where: Path) -> None:
    """Arrays finite, feature width as recorded, and a prediction of the expected shape (oracles excepted)."""
    bad = sorted(k for k, v in arrays.items() if np.issubdtype(v.dtype, np.floating) and not np.isfinite(v).all())
    if bad:
        raise ArtifactError(f"{where}: arrays {bad[:5]} hold NaN or inf; the artifact is damaged, retrain it")
    if meta.feature_dim is not None and router.n_features != meta.feature_dim:
        raise ArtifactError(f"{where}: the router takes {router.n_features} features but meta.feature_dim is "
                            f"{meta.feature_dim}; retrain it")
    if router.name == "oracle":  # routes with the true scores, never from features
        return
    try:
        out = router.predict_utilities(np.zeros((1, int(router.n_features)), dtype=np.float32))
    except (ValueError, RuntimeError, IndexError, TypeError) as exc:
        raise ArtifactError(f"{where}: the arrays do not fit the router ({type(exc).__name__}: {exc}); "
                            "retrain it") from None
    if np.shape(out) != (1, len(router.columns)):
        raise ArtifactError(f"{where}: the router predicts {np.shape(out)[-1]} utilities for {len(router.columns)} "
                            "models; retrain it")


def _digest(files: dict[str, str]) -> str:
    return hashlib.sha256("".join(f"{name}\0{sha}\n" for name, sha in sorted(files.items())).encode()).hexdigest()


def write_manifest(folder: Path) -> str:
    """Hash every file in ``folder`` into its manifest.json (fsynced) and return the artifact's sha256."""
    files = {p.name: file_sha256(str(p)) for p in sorted(folder.iterdir()) if p.is_file() and p.name != MANIFEST}
    digest = _digest(files)
    with open(folder / MANIFEST, "w") as fh:
        json.dump({"schema": MANIFEST_SCHEMA, "files": files, "artifact_sha256": digest}, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    return digest


def verify_manifest(folder: Path, required: tuple[str, ...]) -> str:
    """Check every file the manifest lists (``required`` among them) against its sha256; return artifact_sha256."""
    path = folder / MANIFEST
    if not path.is_file():
        raise ArtifactError(f"{folder} has no {MANIFEST} (an artifact of an older scout, or damaged): retrain it")
    try:
        manifest = json.loads(path.read_text())
        files, digest = dict(manifest["files"]), str(manifest["artifact_sha256"])
        if manifest.get("schema") != MANIFEST_SCHEMA:
            raise ValueError(f"schema {manifest.get('schema')!r}")
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ArtifactError(f"{path} is not a scout artifact manifest ({exc}); retrain or restore it") from None
    missing = [name for name in required if name not in files]
    if missing:
        raise ArtifactError(f"{path} does not list {missing}; retrain or restore the artifact")
    for name, expected in files.items():
        try:
            check_safe_name(name, "artifact file name")
        except UnsafeNameError as exc:
            raise ArtifactError(f"{path}: {exc}") from None
        target = folder / name
        if not target.is_file():
            raise ArtifactError(f"{folder}: {name} is missing; retrain or restore the artifact")
        if file_sha256(str(target)) != expected:
            raise ArtifactError(f"{target} does not match its sha256 in {MANIFEST}: the artifact was modified "
                                "or damaged; retrain or restore it")
    if _digest(files) != digest:
        raise ArtifactError(f"{path}: artifact_sha256 does not match the listed files; retrain or restore it")
    return digest
