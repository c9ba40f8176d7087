"""Wall time of each appendix analysis (scout/routing/evaluation/experiments/) on a GSO-sized synthetic set.

Every analysis runs its per-seed function for each seed in worker processes (one seed per task, as a
flow fans them out; one torch thread each), then its summary; the flow's own overhead (Prefect, Dask,
warehouse writes) comes on top. Defaults: 1,030 objects × 15 views (15,450 rows, GSO's size), d = 4,352
(the paper's feature width), 10 seeds on 2 processes, the paper's settings (RouterSettings(metric='dcd')).
    .venv/bin/python benchmarks/bench_experiments.py [--quick] [--seeds N] [--processes P] [--d D]
        [--objects N] [--analyses proxy_ablation,scalability,sweeps,policy] [--sweeps scout.alpha,knn.k]
--quick: 200 objects, d = 128, 4 seeds, two scanner counts and two values per sweep, to check it runs.
Prints per analysis the wall time, the median wall and CPU seconds of one seed, and the figures it produced.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from scout.routing.evaluation.data import RoutingData
from scout.routing.evaluation.experiments import policy, proxy_ablation, scalability, sweeps
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.registry import RouterSettings

ANALYSES = ("proxy_ablation", "scalability", "sweeps", "policy")
POLICY_ROUTERS = ("scout", "scout-nodc", "knn", "lr")
_data: RoutingData | None = None
_options: dict = {}


def _set_threads() -> None:
    import torch
    torch.set_num_threads(1)


def _sweep_spec(key: str) -> sweeps.SweepSpec:
    spec = sweeps.PAPER_SWEEPS[key]
    return replace(spec, values=spec.values[:2]) if _options["quick"] else spec


def _run_seed(job: tuple[str, str, int]) -> tuple[str, float, float, list[dict]]:
    """One analysis (one sweep, for sweeps) on one seed in a worker: its wall and CPU seconds, and its rows."""
    analysis, part, seed = job
    factory = RouterSettings(metric="dcd")
    start, cpu = time.perf_counter(), time.process_time()
    if analysis == "proxy_ablation":
        rows = proxy_ablation.proxy_ablation_seed(_data, seed, factory)
    elif analysis == "scalability":
        rows = scalability.scalability_seed(_data, seed, factory, counts=_options["counts"])
    elif analysis == "sweeps":
        rows = sweeps.sweep_seed(_data, seed, factory, _sweep_spec(part))
    else:
        rows = policy.policy_seed(_data, seed, factory, POLICY_ROUTERS)
    return part, time.perf_counter() - start, time.process_time() - cpu, rows


def _jobs(analysis: str, n: int) -> list[tuple[str, str, int]]:
    """Per seed one job; a sweeps seed is one job per sweep, so each sweep's cost is timed."""
    if analysis == "sweeps":
        return [(analysis, key, s) for s in sweeps.SWEEP_SEEDS[:n] for key in _options["sweeps"]]
    return [(analysis, analysis, s) for s in range(50, 50 + n)]


def _report_times(analysis: str, results: list[tuple], wall: float, seeds: int) -> None:
    parts: dict[str, list[tuple[float, float]]] = {}
    for part, sec, cpu, _ in results:
        parts.setdefault(part, []).append((sec, cpu))
    for part, times in parts.items():
        if part != analysis:
            print(f"    {part}: {np.median([t[0] for t in times]):.1f} s per seed "
                  f"({np.median([t[1] for t in times]):.1f} CPU s; medians)")
    per_seed = float(np.median([sum(t[0] for t in ts) for ts in zip(*parts.values())]))
    cpu = float(np.median([sum(t[1] for t in ts) for ts in zip(*parts.values())]))
    rows = sum(len(r[3]) for r in results)
    print(f"  {analysis}: wall {wall:.1f} s for {seeds} seeds, {per_seed:.1f} s per seed ({cpu:.1f} CPU s; "
          f"medians), {rows} rows; load average {os.getloadavg()[0]:.2f}")


def _print_proxy(rows: list[dict]) -> None:
    for t in proxy_ablation.proxy_ablation_tests(rows):
        print(f"    weighted vs {t['alternative']:6s}: regret {t['regret_weighted']:.5f} vs "
              f"{t['regret_alternative']:.5f}, p(improvement) {t['p_improvement']}, "
              f"p(deterioration) {t['p_deterioration']}")


def _print_scalability(rows: list[dict]) -> None:
    for s in scalability.scalability_summary(rows):
        if s["subspace"] != "c_dep":
            print(f"    {s['router']:10s} {s['subspace']:5s} K={s['n_invariant']:4d}: regret/input-agnostic "
                  f"{s['normalized_mean']:.4f} ± {s['normalized_se']:.4f}")


def _print_sweeps(rows: list[dict]) -> None:
    curves: dict[tuple, list[str]] = {}
    for s in sweeps.sweep_summary(rows):
        curves.setdefault((s["router"], s["param"], s["subspace"]), []).append(
            f"{s['value']:g}: {s['normalized_mean']:.3f}")
    for (router, param, sub), points in curves.items():
        print(f"    {router}.{param} ({sub}): " + ", ".join(points))


def _print_policy(rows: list[dict]) -> None:
    for s in policy.policy_summary(rows):
        if s["router"] == "scout" and s["grouping"] == "elevation_band" and s["subspace"] == "c0":
            print(f"    scout c0 {s['group']:4s} {s['model']}: chosen {s['chosen_share']:.3f}, "
                  f"best {s['best_share']:.3f}")


PRINTERS: dict[str, Callable[[list[dict]], None]] = {
    "proxy_ablation": _print_proxy, "scalability": _print_scalability, "sweeps": _print_sweeps,
    "policy": _print_policy}


def main() -> None:
    global _data
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--d", type=int, default=None)
    parser.add_argument("--objects", type=int, default=None)
    parser.add_argument("--analyses", default=",".join(ANALYSES))
    parser.add_argument("--sweeps", default=",".join(sweeps.PAPER_SWEEPS), help="which PAPER_SWEEPS to time")
    args = parser.parse_args()
    quick = args.quick
    seeds = args.seeds or (4 if quick else 10)
    d = args.d or (128 if quick else 4352)
    objects = args.objects or (200 if quick else 1030)
    _options.update(quick=quick, counts=(0, 10) if quick else scalability.NUM_SCANNERS,
                    sweeps=args.sweeps.split(","))
    _data = synthetic_scores(n_objects=objects, views=15, n_categories=20, d=d, n_invariant=0, seed=0,
                             elevation_effect=0.02)
    print(f"{len(_data.S):,} × {d:,} synthetic (scout.routing.evaluation.synthetic), {seeds} seeds per analysis on "
          f"{args.processes} process(es) × 1 thread; load average {os.getloadavg()[0]:.2f} at start")
    totals = {}
    with multiprocessing.get_context("fork").Pool(args.processes, initializer=_set_threads) as pool:
        for analysis in args.analyses.split(","):
            start = time.perf_counter()
            results = pool.map(_run_seed, _jobs(analysis, seeds), chunksize=1)
            PRINTERS[analysis]([r for *_, rs in results for r in rs])
            totals[analysis] = time.perf_counter() - start
            _report_times(analysis, results, totals[analysis], seeds)
    print(f"  all analyses: {sum(totals.values()):.1f} s")


if __name__ == "__main__":
    main()
