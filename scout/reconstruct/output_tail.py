"""Drain a child's output pipe in a thread, keeping only its last few kilobytes: a model that floods its output
neither blocks on a full pipe nor fills a disk or the caller's memory, and its last words stay at hand."""

from __future__ import annotations

import threading
from typing import BinaryIO

KEEP_BYTES = 8192


class OutputTail:
    """The last ``KEEP_BYTES`` read from ``stream`` (until its end), and how many bytes came in all."""

    def __init__(self, stream: BinaryIO, name: str = "output-tail") -> None:
        self._stream = stream
        self._tail = bytearray()
        self._lock = threading.Lock()
        self.total = 0
        self._thread = threading.Thread(target=self._drain, daemon=True, name=name)
        self._thread.start()

    def _drain(self) -> None:
        read = getattr(self._stream, "read1", self._stream.read)
        while True:
            try:
                chunk = read(65536)
            except (OSError, ValueError):
                return
            if not chunk:
                return
            with self._lock:
                self.total += len(chunk)
                self._tail += chunk
                del self._tail[:-KEEP_BYTES]

    def mark(self) -> int:
        """A position to read from later (``text(since=mark)``): the bytes seen so far."""
        with self._lock:
            return self.total

    def text(self, since: int = 0, chars: int = 600) -> str:
        """The last ``chars`` characters written after ``since``, or '(empty)'."""
        with self._lock:
            new = min(self.total - since, len(self._tail))
            data = bytes(self._tail[len(self._tail) - new:]) if new > 0 else b""
        return data.decode(errors="replace")[-chars:].strip() or "(empty)"

    def join(self, timeout: float = 5.0) -> None:
        """Wait until the stream has ended (the child has exited and closed it)."""
        self._thread.join(timeout)
