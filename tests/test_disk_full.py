"""A full disk or a read-only artifact folder (issue 17): a failed artifact write leaves nothing behind and names
its path; a stage stops before Prefect or Dask start when its folders cannot be written; a disk that fills up
mid-stage costs only the tasks that hit it (nothing half-written is registered) and a rerun completes."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import scout.atomic
from flows.catalog import add_dataset
from flows.generate import generate_flow
from flows.run import run_flow
from scout.errors import StorageError
from tasks.artifacts import ArtifactStore, read_json, read_npy, read_png
from warehouse import Warehouse

GENERATE = {"protocols": ["custom:30@0;60@120"], "lightings": ["flash"], "width": 64, "height": 64}


def test_enospc_while_writing_an_artifact_leaves_the_old_file_and_names_the_path(tmp_path, monkeypatch):
    store = ArtifactStore(tmp_path / "artifacts")
    store.write_bytes(("views", "a.bin"), b"old content")
    real_write = os.write
    calls = []

    def write_then_fill(fd: int, data) -> int:  # the OS boundary: half a write lands, then the disk is full
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, bytes(data[: len(data) // 2]))
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(scout.atomic.os, "write", write_then_fill)
    with pytest.raises(StorageError) as err:
        store.write_bytes(("views", "a.bin"), b"x" * 100_000)
    assert err.value.errno == errno.ENOSPC and isinstance(err.value, OSError)
    assert str(tmp_path / "artifacts" / "views" / "a.bin") in str(err.value) and "disk is full" in str(err.value)
    assert len(calls) == 2  # the short write was continued, then failed
    monkeypatch.undo()
    assert (tmp_path / "artifacts" / "views" / "a.bin").read_bytes() == b"old content"
    assert sorted(p.name for p in (tmp_path / "artifacts" / "views").iterdir()) == ["a.bin"]  # no temp file left


def _mount(*args: str) -> None:
    subprocess.run(["mount", *args], check=True, capture_output=True)


def _fill(folder: Path, leave: int) -> Path:
    """A file that fills ``folder``'s disk up to ``leave`` free bytes (all of it for 0)."""
    filler = folder / f"filler-{leave}"
    stat = os.statvfs(folder)
    size = max(0, stat.f_bavail * stat.f_frsize - leave)
    with open(filler, "wb") as fh:
        try:
            fh.write(b"\0" * size)
            if not leave:
                fh.write(b"\0" * (1 << 20))  # the rest, whatever the block accounting left
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    return filler


@pytest.fixture
def small_disk(data_dir):
    """``data_dir/artifacts`` on its own 16 MiB tmpfs (a real disk that fills; mounting needs root, as CI runs)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a tmpfs as a small disk (the ENOSPC unit test above runs everywhere)")
    artifacts = Warehouse(data_dir).artifacts_dir
    _mount("-t", "tmpfs", "-o", "size=16m", "tmpfs", str(artifacts))
    try:
        yield artifacts
    finally:
        subprocess.run(["umount", "-l", str(artifacts)], check=False)


def test_a_stage_on_a_read_only_or_full_disk_stops_first_and_mid_stage_enospc_registers_nothing_half_written(
        data_dir, small_disk, prefect_server):
    wh = Warehouse(data_dir)
    add_dataset(wh, "builtin", objects=4)  # its meshes go to the artifact disk too
    _mount("-o", "remount,ro", str(small_disk))
    with pytest.raises(StorageError, match=rf"cannot create a file beside {small_disk}/.*Read-only file system"):
        run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    _mount("-o", "remount,rw", str(small_disk))
    full = _fill(small_disk, 0)
    with pytest.raises(StorageError, match=rf"cannot write {small_disk}/.*disk is full"):
        run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    full.unlink()
    assert wh.rows("SELECT count(*) FROM views") == [(0,)]  # both stopped before rendering anything

    nearly = _fill(small_disk, 96 * 1024)  # 8 views (~25 KiB each) do not fit in the 96 KiB left
    summary = run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    assert summary["failed"] > 0 and summary["computed"] < 8
    assert all("No space left on device" in f and str(small_disk) in f for f in summary["failures"])
    stored = wh.query("SELECT * FROM views").to_pylist()
    assert len(stored) == summary["computed"]
    for row in stored:  # every registered view's files are whole
        assert read_png(row["image_uri"]).shape[:2] == read_npy(row["depth_uri"]).shape == (64, 64)
        assert read_png(row["mask_uri"]).shape[:2] == (64, 64) and read_json(row["camera_uri"])
    assert not [p for p in Path(small_disk).rglob("*") if p.name.startswith(".tmp-")]

    nearly.unlink()
    again = run_flow(generate_flow, data_dir, workers=1, **GENERATE)
    assert again["failed"] == 0 and again["computed"] == 8 - len(stored)
    assert wh.rows("SELECT count(*) FROM views") == [(8,)]
