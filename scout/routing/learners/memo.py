"""Content-addressed memo of expensive training steps, shared by the routers fitted in one process.

The evaluation protocol fits every router on the same train+val rows of a seed, one after another
in one process (tasks/evaluate.py), and some of them repeat each other's work exactly: ``zooter``
trains the very network ``scout-nodc`` trains, ``lr`` and SCOUT's z-hat solve ridge systems with the
same centred Gram matrix, and SCOUT fits that differ only in z-hat's settings share p-hat and its CV
statistics. Keys hash the inputs' bytes, so a stored value is reused only for
identical inputs and a hit returns what the computation would (the memo never changes a number).
Only the last few values are kept.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import TypeVar

import numpy as np

T = TypeVar("T")
_CAPACITY = 4  # a seed needs at most three (Gram matrix, network, CV statistics); the Gram matrix is d x d float32
_values: OrderedDict[Hashable, object] = OrderedDict()
_lock = threading.Lock()


def content_digest(*arrays: np.ndarray, algorithm: str = "sha1") -> str:
    """Hex digest over the arrays' shapes, dtypes and bytes (object arrays as their strings), without copies."""
    digest = hashlib.new(algorithm)
    for arr in arrays:
        arr = np.asarray(arr)
        if arr.dtype == object:
            arr = np.asarray([str(v) for v in arr.reshape(-1)]).reshape(arr.shape)
        arr = np.ascontiguousarray(arr)
        digest.update(f"{arr.shape}|{arr.dtype.str}|".encode())
        digest.update(arr.reshape(-1).view(np.uint8))
    return digest.hexdigest()


def memoized(key: Hashable, compute: Callable[[], T]) -> T:
    """compute() once per key among the last _CAPACITY keys of this process; callers must not mutate the value."""
    with _lock:
        if key in _values:
            _values.move_to_end(key)
            return _values[key]  # type: ignore[return-value]
    value = compute()
    with _lock:
        _values[key] = value
        while len(_values) > _CAPACITY:
            _values.popitem(last=False)
    return value
