"""The artifact store: files addressed by URI, written atomically (temp name, fsync, rename).

A local root gives ``file://`` URIs; any other fsspec URL (shared storage for a cluster) works the same
way through fsspec. A file only becomes visible under its final name once complete, so a crash never
leaves a half-written artifact where a row could point.
"""

from __future__ import annotations

import io
import json
import uuid
from pathlib import Path
from urllib.parse import urlparse

import fsspec
import numpy as np
from PIL import Image

from scout.atomic import ensure_dir, write_bytes_atomic
from scout.ids import check_safe_name


class ArtifactStore:
    def __init__(self, root: str | Path):
        root = str(root)
        self.local = urlparse(root).scheme in ("", "file")
        if self.local:
            self.root = Path(urlparse(root).path if root.startswith("file:") else root).resolve()
            ensure_dir(self.root)
        else:
            self.root_url = root.rstrip("/")
            self.fs, _ = fsspec.core.url_to_fs(root)

    def uri(self, *parts: str) -> str:
        for part in parts:
            check_safe_name(part, "artifact path component")
        if self.local:
            return self.root.joinpath(*parts).as_uri()
        return "/".join([self.root_url, *parts])

    def write_bytes(self, parts: tuple[str, ...], data: bytes) -> str:
        uri = self.uri(*parts)
        if self.local:
            final = self.root.joinpath(*parts)
            ensure_dir(final.parent)
            write_bytes_atomic(final, data)  # a failed write leaves nothing and names the path (StorageError)
        else:
            tmp = f"{uri}.tmp-{uuid.uuid4().hex}"
            self.fs.pipe(tmp, data)
            self.fs.mv(tmp, uri)
        return uri

    def write_png(self, parts: tuple[str, ...], image: np.ndarray) -> str:
        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="PNG")
        return self.write_bytes(parts, buf.getvalue())

    def write_npy(self, parts: tuple[str, ...], array: np.ndarray) -> str:
        buf = io.BytesIO()
        np.save(buf, array, allow_pickle=False)
        return self.write_bytes(parts, buf.getvalue())

    def write_json(self, parts: tuple[str, ...], payload: dict) -> str:
        return self.write_bytes(parts, json.dumps(payload, indent=1, sort_keys=True).encode())


def read_bytes(uri: str) -> bytes:
    with fsspec.open(uri, "rb") as fh:
        return fh.read()


def read_png(uri: str) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(read_bytes(uri))))


def read_npy(uri: str) -> np.ndarray:
    return np.load(io.BytesIO(read_bytes(uri)), allow_pickle=False)


def read_json(uri: str) -> dict:
    return json.loads(read_bytes(uri))


def local_copy(uri: str, directory: Path) -> Path:
    """A local path holding the artifact (the file itself when it is local)."""
    parsed = urlparse(uri)
    if parsed.scheme in ("", "file"):
        return Path(parsed.path)
    target = directory / Path(parsed.path).name
    target.write_bytes(read_bytes(uri))
    return target
