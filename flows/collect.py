"""Gather task futures as they finish: store each one's rows at once (a stopped run keeps what finished),
report progress with an ETA (a live bar at a terminal), and never let one failing batch lose the others' rows."""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass
from typing import IO, Any, Callable, Sequence

from prefect.futures import as_completed


def progress_logger() -> logging.Logger:
    """``scout.progress``: one line per update on stderr, outside Prefect's log capture (which is at WARNING)."""
    logger = logging.getLogger("scout.progress")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
        logger.propagate = False
    return logger


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """Done/total units of one stage: a live rich progress bar when ``stream`` (stderr) is a terminal, otherwise a
    line with elapsed time and an ETA from the rate so far on the first update, at most every ``every_s``, and at
    the end. Call ``close()`` when the stage is over (it leaves the finished bar on screen)."""

    def __init__(self, stage: str, total: int, unit: str, every_s: float = 10.0, stream: IO[str] | None = None) -> None:
        self.stage, self.total, self.unit, self.every_s = stage, total, unit, every_s
        self.done = 0
        self.start = time.perf_counter()
        self.last = float("-inf")
        stream = stream or sys.stderr
        self.bar = _bar(stream) if total and stream.isatty() else None
        if self.bar is not None:
            self.task = self.bar.add_task(stage, total=total, unit=unit)
            self.bar.start()
        self.log = progress_logger()

    def advance(self, units: int) -> None:
        self.done += units
        if self.bar is not None:
            self.bar.advance(self.task, units)
            return
        now = time.perf_counter()
        if now - self.last < self.every_s and self.done < self.total:
            return
        self.last = now
        elapsed = now - self.start
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        eta_text = _clock(eta) if eta == eta else "?"
        self.log.info(f"  {self.stage}: {self.done}/{self.total} {self.unit}  elapsed {_clock(elapsed)}  ETA {eta_text}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _bar(stream: IO[str]):
    """A rich Progress on ``stream``: stage, bar, done/total units, elapsed, ETA."""
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress as RichProgress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    return RichProgress(TextColumn("  [bold]{task.description}[/bold]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[unit]}"), TextColumn("elapsed"), TimeElapsedColumn(),
                        TextColumn("ETA"), TimeRemainingColumn(), console=Console(file=stream))


def failure_text(exc: BaseException) -> str:
    """One line for a failed task; a worker that died under it (out of memory, killed) says so and what to do."""
    text = f"{type(exc).__name__}: {exc}"
    if type(exc).__name__ == "KilledWorker":
        text += (" -- a Dask worker died running it (out of memory, or killed); its cells stay missing and the next "
                 "run retries them (give workers more memory, e.g. fewer --workers)")
    return text


@dataclass(frozen=True)
class Collected:
    """What a stage's futures gave: rows stored, one 'label: error' line per failed future, and how many units
    (cells, views, seeds) those failed futures held (and which they were), so a stage's "failed" count counts
    what failed."""

    stored: int
    failures: list[str]
    failed_units: int
    failed_index: list[int]


def collect(futures: Sequence, labels: Sequence[str], store: Callable[[Any], int], stage: str,
            units: Sequence[int] | None = None, unit: str = "cells") -> Collected:
    """Call ``store(result)`` for each future as soon as it completes. ``units[i]`` is future i's share of the
    stage's work (default 1 each)."""
    units = list(units) if units is not None else [1] * len(futures)
    index = {id(f): i for i, f in enumerate(futures)}
    progress = Progress(stage, sum(units), unit)
    stored, failures, failed_index = 0, [], []
    try:
        for future in as_completed(list(futures)):
            i = index[id(future)]
            try:
                result = future.result()
            except Exception as exc:  # a task's own error: recorded, reported, and retried by the next run
                failures.append(f"{labels[i]}: {failure_text(exc)}")
                failed_index.append(i)
            else:
                stored += store(result)
            progress.advance(units[i])
    finally:
        progress.close()
    failures.sort()  # completion order varies between runs; the report should not
    return Collected(stored, failures, sum(units[i] for i in failed_index), sorted(failed_index))


def drain(futures: Sequence, labels: Sequence[str], store: Callable[[Any], int], stage: str,
          units: Sequence[int] | None = None, unit: str = "cells") -> tuple[int, list[str]]:
    """collect() as (rows stored, failure lines)."""
    done = collect(futures, labels, store, stage, units, unit)
    return done.stored, done.failures
