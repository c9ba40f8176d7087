"""Tasks hand the allocator's free pages back to the OS when they end (tasks/memory.py)."""

from __future__ import annotations

import inspect
import os
import sys

import pytest

from tasks.memory import release_free_memory, releasing_memory, worker_task
from tasks.score import score_cells_of_object, score_object_cells


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="malloc_trim is glibc's; CI runs on Linux")
def test_freed_heap_pages_go_back_to_the_os():
    # 160 MB of heap blocks with one in 32 kept: the freed ones sit between live ones, where free() keeps them
    blocks = [bytearray(4096) for _ in range(40_000)]
    kept = blocks[::32]
    del blocks
    before = _rss_mb()
    assert release_free_memory()
    assert before - _rss_mb() > 80, "malloc_trim(0) returned less than half of the freed 160 MB"
    assert all(len(b) == 4096 for b in kept)  # live memory is untouched


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="malloc_trim is glibc's; CI runs on Linux")
def test_a_task_function_gives_back_what_it_freed_when_it_returns():
    def churn() -> list[bytearray]:  # 160 MB allocated, 5 MB of it still live when it returns
        blocks = [bytearray(4096) for _ in range(40_000)]
        return blocks[::32]

    release_free_memory()  # no free pages left for churn to reuse: each call grows the heap anew
    before = _rss_mb()
    kept = releasing_memory(churn)()
    assert _rss_mb() - before < 60, "the wrapped function's freed pages stayed resident"
    assert len(kept) == 1250


def test_it_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("SCOUT_RELEASE_MEMORY", "0")
    assert release_free_memory() is False


def test_a_wrapped_function_keeps_its_signature_result_and_errors():
    def divide(a: int, b: int = 1) -> float:
        return a / b

    wrapped = releasing_memory(divide)
    assert inspect.signature(wrapped) == inspect.signature(divide)
    assert wrapped(6, b=3) == 2.0
    with pytest.raises(ZeroDivisionError):
        wrapped(1, 0)
    flow_task = worker_task("divide")(divide)
    assert flow_task.name == "divide" and flow_task.fn(6, 2) == 3.0


def test_pipeline_tasks_keep_their_parameters():
    # Prefect records a task run's parameters from the signature: the wrapper must not hide it
    assert inspect.signature(score_object_cells.fn) == inspect.signature(score_cells_of_object)
