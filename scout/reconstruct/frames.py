"""The isolated model process's wire format: one JSON object per frame, prefixed by its length (4 bytes, big
endian). JSON only, so nothing a model process sends back is ever unpickled."""

from __future__ import annotations

import json
import struct
from typing import Any, BinaryIO

from scout.errors import ScoutError

HEADER = struct.Struct(">I")
MAX_FRAME_BYTES = 16 * 1024 * 1024  # requests and answers are small; a larger length means a corrupt stream


class FrameError(ScoutError):
    """The byte stream between scout and its model process is not a sequence of frames."""


def encode_frame(message: dict[str, Any]) -> bytes:
    body = json.dumps(message, allow_nan=True).encode()
    return HEADER.pack(len(body)) + body


def read_frame(stream: BinaryIO) -> dict[str, Any] | None:
    """The next frame from a blocking stream; None at a clean end of stream."""
    header = stream.read(HEADER.size)
    if not header:
        return None
    if len(header) < HEADER.size:
        raise FrameError("the stream ended inside a frame header")
    (length,) = HEADER.unpack(header)
    if length > MAX_FRAME_BYTES:
        raise FrameError(f"frame of {length} bytes announced (more than {MAX_FRAME_BYTES}): corrupt stream")
    body = stream.read(length)
    if len(body) < length:
        raise FrameError("the stream ended inside a frame")
    return _decode(body)


class FrameDecoder:
    """Incremental decoding for a non-blocking reader: feed bytes as they arrive, take whole frames."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[dict[str, Any]]:
        self._buffer += data
        frames = []
        while len(self._buffer) >= HEADER.size:
            (length,) = HEADER.unpack_from(self._buffer)
            if length > MAX_FRAME_BYTES:
                raise FrameError(f"frame of {length} bytes announced (more than {MAX_FRAME_BYTES}): corrupt stream")
            if len(self._buffer) < HEADER.size + length:
                break
            body = bytes(self._buffer[HEADER.size:HEADER.size + length])
            del self._buffer[:HEADER.size + length]
            frames.append(_decode(body))
        return frames


def _decode(body: bytes) -> dict[str, Any]:
    try:
        message = json.loads(body)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FrameError(f"a frame is not JSON: {exc}") from exc
    if not isinstance(message, dict):
        raise FrameError(f"a frame holds a {type(message).__name__}, not an object")
    return message
