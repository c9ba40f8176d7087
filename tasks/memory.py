"""Tasks give the heap's free pages back to the operating system when they end.

glibc keeps freed memory in its arenas for reuse and returns only the top of the main heap to the OS, so a
long-lived Dask worker's resident memory rose task after task in the 78-scan soaks (the score workers' lowest
samples by ~300 MB over the stage) while its live memory stayed flat: the same score tasks run in one process
held 392-396 MB after ``malloc_trim(0)`` and 486-537 MB without it
(benchmarks/results/score_memory/). ``malloc_trim(0)`` returns every whole free page of every arena; it does not
move or free live memory, so no result changes. Where there is no glibc (macOS, musl) nothing is done.

``SCOUT_RELEASE_MEMORY=0`` turns it off (benchmarks/bench_score_memory.py measures with and without).
"""

from __future__ import annotations

import ctypes
import functools
import os
from typing import Callable, ParamSpec, TypeVar

from prefect import Task, task

P = ParamSpec("P")
R = TypeVar("R")


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):  # no glibc here
        return None


def release_free_memory() -> bool:
    """Return the allocator's free pages to the OS; False where that is not possible or turned off."""
    trim = _malloc_trim()
    if trim is None or os.environ.get("SCOUT_RELEASE_MEMORY", "1") == "0":
        return False
    trim(0)
    return True


def releasing_memory(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn``, followed by release_free_memory() however it ends."""
    @functools.wraps(fn)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return fn(*args, **kwargs)
        finally:
            release_free_memory()
    return run


def worker_task(name: str) -> Callable[[Callable[P, R]], Task[P, R]]:
    """A Prefect task named ``name`` that releases free memory when it ends (every task a worker runs)."""
    return lambda fn: task(name=name)(releasing_memory(fn))
