"""Deterministic row identities: the same inputs always give the same key (DESIGN.md, identity)."""

from __future__ import annotations

import hashlib
import json
import re

from scout.errors import UnsafeNameError

_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
# Model names are keys, never path components (artifacts are named by recon_id), and carry a configuration
# after '@' (scanner-tsdf@16); they still exclude '/', whitespace and quotes so they print and query safely.
_MODEL_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._@+-]{0,127}$")


def stable_hash(*parts: object, length: int = 16) -> str:
    """Hex digest of the canonical JSON of ``parts``; floats are rounded so 45 and 45.0 agree."""
    def canon(value: object) -> object:
        if isinstance(value, float):
            return round(value, 6)
        if isinstance(value, (list, tuple)):
            return [canon(v) for v in value]
        if isinstance(value, dict):
            return {str(k): canon(v) for k, v in sorted(value.items())}
        return value

    payload = json.dumps([canon(p) for p in parts], separators=(",", ":"), sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:length]


def check_safe_name(name: str, what: str = "name") -> str:
    """Return ``name`` if it is usable as one path component, else raise UnsafeNameError."""
    if not isinstance(name, str) or not _SAFE_NAME.match(name) or name in {".", ".."}:
        raise UnsafeNameError(
            f"{what} {name!r} is not a safe path component: use 1-128 characters from "
            "letters, digits, '.', '_' and '-', starting with a letter or digit"
        )
    return name


def check_model_name(name: str, what: str = "model name") -> str:
    """Return ``name`` if it is a valid model name (a safe name that may also hold '@' and '+'), else raise."""
    if not isinstance(name, str) or not _MODEL_NAME.match(name):
        raise UnsafeNameError(
            f"{what} {name!r} is not a valid model name: use 1-128 characters from letters, digits, "
            "'.', '_', '-', '@' and '+', starting with a letter or digit"
        )
    return name


def object_id(dataset: str, name: str) -> str:
    return "obj_" + stable_hash("object", dataset, name)


def view_id(object_id_: str, protocol: str, elevation: float, azimuth: float, lighting: str,
            renderer_config: str) -> str:
    return "view_" + stable_hash("view", object_id_, protocol, float(elevation), float(azimuth),
                                 lighting, renderer_config)


def recon_id(source_id: str, model: str, model_version: str) -> str:
    """``source_id`` is a view_id (viewpoint-dependent model) or an object_id (view-invariant)."""
    return "rec_" + stable_hash("recon", source_id, model, model_version)


def file_sha256(path: str, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()
