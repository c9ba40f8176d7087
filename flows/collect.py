"""Gather the rows of a batch of task futures; one failing batch never loses the others' rows."""

from __future__ import annotations

from typing import Sequence


def collect_rows(futures: Sequence, labels: Sequence[str]) -> tuple[list[dict], list[str]]:
    """All rows the futures returned, and one 'label: error' line per future that raised."""
    rows: list[dict] = []
    failures: list[str] = []
    for future, label in zip(futures, labels):
        try:
            rows.extend(future.result())
        except Exception as exc:  # a task's own error: recorded, reported, and retried by the next run
            failures.append(f"{label}: {type(exc).__name__}: {exc}")
    return rows, failures
