"""Waiting for the warehouse instead of failing: DuckDB's file lock (one writing process, or any number of
reading ones, per file) and scout's writer lock (one scout run writing a data directory at a time).

Both waits back off up to ``$SCOUT_LOCK_WAIT_S`` seconds (default 120), say once who holds the lock, and then
stop with a WarehouseLockedError naming the holder (DuckDB's lock error names its PID and program).
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import socket
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterator, TypeVar

import duckdb

from scout.atomic import pid_alive
from warehouse.errors import WarehouseError, WarehouseLockedError

LOCK_WAIT_ENV = "SCOUT_LOCK_WAIT_S"
DEFAULT_LOCK_WAIT_S = 120.0
WRITER_LOCK_FILE = "writer.lock"
_HOLDER = re.compile(r"Conflicting lock is held in (?P<program>.*?) \(PID (?P<pid>\d+)\)")
T = TypeVar("T")


def lock_wait_s() -> float:
    """How long a blocked open waits: ``$SCOUT_LOCK_WAIT_S`` (seconds, >= 0) or 120."""
    raw = os.environ.get(LOCK_WAIT_ENV)
    if raw is None:
        return DEFAULT_LOCK_WAIT_S
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value >= 0:
        raise WarehouseError(f"{LOCK_WAIT_ENV}={raw!r} is not a number of seconds >= 0")
    return value


def notice(message: str) -> None:
    """One line for the person running scout, on stderr (outside Prefect's log capture)."""
    print(f"scout: {message}", file=sys.stderr, flush=True)


def delays(wait_s: float) -> Iterator[float]:
    """Sleep intervals of an exponential back-off (0.1 s growing to 5 s) that end once ``wait_s`` has passed."""
    deadline = time.monotonic() + wait_s
    delay = 0.1
    while (left := deadline - time.monotonic()) > 0:
        yield min(delay, left)
        delay = min(delay * 1.6, 5.0)


def retry_while_locked(attempt: Callable[[], T], busy: Callable[[Exception], str | None], wait_s: float,
                       what: str) -> T:
    """``attempt()`` until it stops failing with an error ``busy`` names a holder for, or raise after ``wait_s``."""
    told = False
    schedule = delays(wait_s)
    while True:
        try:
            return attempt()
        except Exception as exc:
            holder = busy(exc)
            if holder is None:
                raise
            delay = next(schedule, None)
            if delay is None:
                raise WarehouseLockedError(f"{what} is locked by {holder} (waited {wait_s:.0f} s; "
                                           f"{LOCK_WAIT_ENV} sets the wait)", holder) from None
            if not told:
                notice(f"{what} is locked by {holder}; waiting up to {wait_s:.0f} s ({LOCK_WAIT_ENV} sets it)")
                told = True
            time.sleep(delay)


def duckdb_lock_holder(exc: Exception) -> str | None:
    """'PID 123 (/usr/bin/duckdb)' when ``exc`` is DuckDB's could-not-set-lock error, else None."""
    if not isinstance(exc, duckdb.IOException):
        return None
    text = str(exc)
    match = _HOLDER.search(text)
    if match:
        return f"PID {match['pid']} ({match['program']})"
    return "another process" if "Could not set lock" in text else None


def connect_waiting(path: Path, read_only: bool, config: dict, wait_s: float | None = None
                    ) -> duckdb.DuckDBPyConnection:
    """A DuckDB connection to ``path``, waiting (with back-off) while another process holds its lock."""
    wait = lock_wait_s() if wait_s is None else wait_s

    def attempt() -> duckdb.DuckDBPyConnection:
        try:
            return duckdb.connect(str(path), read_only=read_only, config=config)
        except duckdb.IOException as exc:
            if duckdb_lock_holder(exc) is None:
                raise WarehouseError(f"cannot open {path}: {str(exc).splitlines()[0]}") from exc
            raise

    return retry_while_locked(attempt, duckdb_lock_holder, wait, f"the warehouse {path}")


class _Busy(Exception):
    def __init__(self, holder: str):
        self.holder = holder


class WriterLock:
    """scout's lock on a data directory: one writing run at a time (two runs would compute every cell twice).

    An exclusive ``flock`` on ``<data_dir>/writer.lock``, which the OS drops when its holder dies, so a stale lock
    (a killed run) never blocks; the file holds the holder's PID, host, start time and command for the message.
    Re-entrant within a process (a pipeline's stages share their run's lock).
    """

    _held: dict[Path, tuple[int, int]] = {}  # path -> (fd, depth)

    def __init__(self, data_dir: Path, wait_s: float | None = None):
        self.path = Path(data_dir).resolve() / WRITER_LOCK_FILE
        self.wait_s = lock_wait_s() if wait_s is None else wait_s

    def holder(self) -> dict:
        """What the lock file says of its (last) holder, or {}."""
        try:
            return json.loads(self.path.read_text() or "{}")
        except (OSError, ValueError):
            return {}

    @staticmethod
    def _describe(info: dict, holding: bool = True) -> str:
        if not info:
            return "another process"
        text = (f"scout run PID {info.get('pid')} on {info.get('host')} since {info.get('started')} "
                f"(`{info.get('command')}`)")
        if holding and info.get("host") == socket.gethostname() and not pid_alive(int(info.get("pid", 0))):
            text += ", which has exited: a child process it left holds the lock"
        return text

    def _try(self) -> int:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _Busy(self._describe(self.holder())) from None
        return fd

    def __enter__(self) -> "WriterLock":
        if self.path in self._held:
            fd, depth = self._held[self.path]
            self._held[self.path] = (fd, depth + 1)
            return self
        fd = retry_while_locked(self._try, lambda e: e.holder if isinstance(e, _Busy) else None, self.wait_s,
                                f"the data directory {self.path.parent} (another scout run writes it)")
        previous = self.holder()  # what a holder that released cleanly leaves is an empty file
        if previous:
            notice(f"taking over the writer lock of {self._describe(previous, holding=False)}, which ended without "
                   f"releasing it")
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "command": " ".join(sys.argv)[:300]}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._held[self.path] = (fd, 1)
        return self

    def __exit__(self, *exc_info: object) -> None:
        fd, depth = self._held[self.path]
        if depth > 1:
            self._held[self.path] = (fd, depth - 1)
            return
        del self._held[self.path]
        os.ftruncate(fd, 0)  # an empty file: released cleanly
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
