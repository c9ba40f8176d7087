"""Atomic file writes (temp name in the same folder, fsync, rename): a reader never sees half a file, and a write
that fails (disk full, read-only folder) leaves nothing behind and says which path it could not write."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from scout.errors import StorageError


def _storage_error(exc: OSError, path: Path, doing: str) -> StorageError:
    hint = " (the disk is full: free space and rerun, finished work is kept)" if exc.errno == 28 else ""
    return StorageError(exc.errno, f"cannot {doing} {path}: {exc.strerror or exc}{hint}")


def write_bytes_atomic(path: Path, data: bytes, mode: int = 0o644) -> None:
    """Write ``data`` to ``path`` so that ``path`` holds either its old content or all of ``data``.

    Raises StorageError (an OSError with the errno) naming ``path`` when it cannot be written.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".tmp-{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _storage_error(exc, path, "create a file beside") from None
    try:
        os.chmod(tmp, mode)  # mkstemp makes 0600; artifacts are meant to be shared
        view = memoryview(data)
        while view:  # os.write may write less than asked
            view = view[os.write(fd, view):]
        os.fsync(fd)
        os.close(fd)
        fd = -1
        os.replace(tmp, path)
    except BaseException as exc:
        if fd >= 0:
            os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, StorageError):
            raise _storage_error(exc, path, "write") from None
        raise


def fsync_dir(path: Path) -> None:
    """Make a rename inside ``path`` durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def ensure_dir(folder: Path) -> None:
    """``mkdir -p folder``, raising StorageError naming it."""
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _storage_error(exc, Path(folder), "create the folder") from None


def check_writable(folder: Path) -> None:
    """Create ``folder`` if needed and write, fsync and remove a probe file in it; StorageError naming it if not."""
    folder = Path(folder)
    ensure_dir(folder)
    probe = folder / f".scout-write-probe-{os.getpid()}"
    write_bytes_atomic(probe, b"\0" * 4096)
    probe.unlink()


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this host (a temp file's or a lock's writer may have been killed)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True
