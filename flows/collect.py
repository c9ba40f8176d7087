"""Gather the rows of a batch of task futures; one failing batch never loses the others' rows."""

from __future__ import annotations

from typing import Sequence


def collect_results(futures: Sequence, labels: Sequence[str]) -> tuple[list, list[str]]:
    """Each future's result (in order, skipping failures) and one 'label: error' line per future that raised."""
    results: list = []
    failures: list[str] = []
    for future, label in zip(futures, labels):
        try:
            results.append(future.result())
        except Exception as exc:  # a task's own error: recorded, reported, and retried by the next run
            failures.append(f"{label}: {type(exc).__name__}: {exc}")
    return results, failures


def collect_rows(futures: Sequence, labels: Sequence[str]) -> tuple[list[dict], list[str]]:
    """All rows of futures that return lists of rows, and the failure lines."""
    results, failures = collect_results(futures, labels)
    return [row for rows in results for row in rows], failures
