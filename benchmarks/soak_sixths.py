"""Peak and lowest memory per worker in each sixth of the reconstruct and score stages, from the CSV that
`bench_soak.py --samples-out` writes (a stage runs from the previous stage's last progress event to its own).

    python benchmarks/soak_sixths.py benchmarks/results/soak_ycb78_recycled/samples.csv
"""

from __future__ import annotations

import argparse
import collections
import csv
from pathlib import Path

PARTS = 6


def stage_bounds(events: dict[str, list[float]]) -> dict[str, tuple[float, float]]:
    """(start, end) seconds per stage: from the previous stage's last progress event to its own last one."""
    order = sorted(events, key=lambda stage: min(events[stage]))
    return {stage: (max(events[order[i - 1]]) if i else 0.0, max(events[stage])) for i, stage in enumerate(order)}


def sixths(samples: list[tuple[float, float]], start: float, end: float) -> list[list[float]]:
    """The samples' values in each of PARTS equal time slices of [start, end]."""
    width = (end - start) / PARTS
    parts: list[list[float]] = [[] for _ in range(PARTS)]
    for t, value in samples:
        if start <= t <= end:
            parts[min(int((t - start) / width), PARTS - 1)].append(value)
    return parts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("samples", type=Path)
    args = parser.parse_args()
    events: dict[str, list[float]] = collections.defaultdict(list)
    memory: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    with args.samples.open() as f:
        for row in csv.DictReader(f):
            if row["kind"] == "cells_done":
                events[row["worker_or_stage"]].append(float(row["t_s"]))
            elif row["kind"] == "memory_mb":
                memory[row["worker_or_stage"]].append((float(row["t_s"]), float(row["value"])))
    bounds = stage_bounds(events)
    for stage in ("reconstruct", "score"):
        start, end = bounds[stage]
        print(f"{stage}: {start:.0f}-{end:.0f} s ({end - start:.0f} s)")
        for worker, samples in sorted(memory.items()):
            parts = sixths(samples, start, end)
            if any(parts):
                print(f"  worker {worker}: peaks {[round(max(p)) if p else None for p in parts]} MB, "
                      f"lowest {[round(min(p)) if p else None for p in parts]} MB")


if __name__ == "__main__":
    main()
