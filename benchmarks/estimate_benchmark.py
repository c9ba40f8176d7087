"""Pilot of `scout benchmark-data`: its composition on a few objects per source through the whole pipeline, with
per-stage timings, and the full build's estimate from the measured rates (benchmarks/results/benchmark_estimate.md).

Each stage's time in the pilot, minus a start-up it pays once (its flow with nothing to do, measured by a second
run of the same pipeline), is divided by its cells (views, reconstructions by kind, distinct meshes scored) and
multiplied by the full composition's cells, twice: from its wall seconds (as loaded as the machine was) and from
the CPU seconds of the whole process tree during the stage, spread over the two workers (an idle machine). Evaluate grows faster than its rows (routers fit on all training
rows), so it is measured apart: one seed of every router on a synthetic score matrix of the full benchmark's
shape (scout.routing.evaluation.synthetic), one seed per process as tasks/evaluate.py runs them.
Not a make-bench benchmark (it takes tens of minutes):
    .venv/bin/python benchmarks/estimate_benchmark.py [--builtin 6] [--ycb 6] [--seeds 2] [--data-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

BUILTIN_FULL, YCB_FULL = 48, 78
VIEWPOINTS = {"gso15": 15, "ycb13": 13}
LIGHTINGS = 2
EVAL_METRICS, SEEDS_FULL, WORKERS = 3, 150, 2


def full_cells(n_builtin: int = BUILTIN_FULL, n_ycb: int = YCB_FULL) -> dict[str, int]:
    """Cells of the full composition (flows/presets.py benchmark_config)."""
    from flows.presets import BENCHMARK_PROTOCOLS

    views = {src: sum(VIEWPOINTS[p] for p in protocols) * LIGHTINGS for src, protocols in BENCHMARK_PROTOCOLS.items()}
    n_views = n_builtin * views["builtin"] + n_ycb * views["ycb-pip"]
    return {"objects": n_builtin + n_ycb, "views": n_views, "viewpoints": n_views // LIGHTINGS}


def pilot_counts(wh) -> dict[str, int]:
    """What the pilot warehouse holds, per stage's cell kind."""
    (objects,) = wh.rows("SELECT count(*) FROM objects WHERE valid")[0]
    (views,) = wh.rows("SELECT count(*) FROM views")[0]
    dep, inv = wh.rows("SELECT count(*) FILTER (WHERE view_id IS NOT NULL), count(*) FILTER (WHERE view_id IS NULL)"
                       " FROM reconstructions")[0]
    (meshes,) = wh.rows("SELECT count(DISTINCT coalesce(mesh_sha256, recon_id)) FROM reconstructions")[0]
    return {"objects": objects, "views": views, "dependent": dep, "invariant": inv, "meshes": meshes,
            "viewpoints": views // LIGHTINGS}


def model_seconds(wh) -> list[tuple]:
    """Per model of the pilot: name, runs, sum of wall s, failures, and whether it is view-invariant (as stored)."""
    return wh.rows("""SELECT r.model, count(*), sum(r.wall_s), count(*) FILTER (WHERE r.status <> 'ok'),
                             any_value(m.kind) = 'view_invariant'
                      FROM reconstructions r
                      JOIN models m ON m.model = r.model AND m.model_version = r.model_version
                      GROUP BY r.model ORDER BY r.model""")


def tree_cpu_seconds() -> float:
    """CPU seconds of this process and all its descendants so far (reaped children included): the Dask workers,
    their model children, the Prefect API server."""
    import psutil

    total = 0.0
    me = psutil.Process()
    for proc in [me, *me.children(recursive=True)]:
        try:
            times = proc.cpu_times()
        except psutil.Error:  # ended between the listing and the reading
            continue
        total += times.user + times.system + times.children_user + times.children_system
    return total


def run_pilot(data_dir: Path, n_builtin: int, n_ycb: int, seeds: int) -> tuple[dict, dict]:
    """({stage: (wall s, CPU s)} of the first run, of the second run with nothing missing); CPU s of a stage is the
    process tree's CPU since the previous stage ended (the first stage's includes the API and cluster start)."""
    from flows.pipeline import run_pipeline
    from flows.presets import benchmark_config

    config = benchmark_config(seeds=list(range(50, 50 + seeds)), builtin_objects=n_builtin, ycb_limit=n_ycb)
    timings = []
    for _ in range(2):
        seconds: dict[str, tuple[float, float]] = {}
        last = [tree_cpu_seconds()]

        def record(summary: dict) -> None:
            cpu = tree_cpu_seconds()
            wall0, cpu0 = seconds.get(summary["stage"], (0.0, 0.0))
            seconds[summary["stage"]] = (wall0 + summary["seconds"], cpu0 + cpu - last[0])
            last[0] = cpu
            print(f"  {summary['stage']:12s} {summary.get('computed', 0):7d} computed {summary['seconds']:8.1f} s "
                  f"{seconds[summary['stage']][1]:8.1f} CPU s"
                  + (f"  ({summary['distinct_meshes']} distinct meshes of {summary['reconstructions']})"
                     if "distinct_meshes" in summary else ""), flush=True)

        start, cpu_start = time.perf_counter(), tree_cpu_seconds()
        run_pipeline(data_dir, config, workers=WORKERS, progress=record)
        seconds["total"] = (time.perf_counter() - start, tree_cpu_seconds() - cpu_start)
        timings.append(seconds)
        print(f"  run total {seconds['total'][0]:.1f} s, {seconds['total'][1]:.1f} CPU s", flush=True)
    return timings[0], timings[1]


def evaluate_seed_seconds(n_objects: int, views: int, d: int, n_dependent: int, n_invariant: int) -> float:
    """CPU seconds of one seed of every router (one process, one thread) on a synthetic matrix of this shape."""
    from scout.routing.evaluation.protocol import evaluate_seed
    from scout.routing.evaluation.synthetic import synthetic_scores
    from scout.routing.registry import make_router
    from flows.evaluate import ALL_ROUTERS

    data = synthetic_scores(n_objects=n_objects, views=views, n_categories=20, d=d, n_dependent=n_dependent,
                            n_invariant=n_invariant, seed=0)
    # the paper's default cost vectors are for its five columns; this pool's are as long as its models
    k = n_dependent + n_invariant
    costs = {"latency": np.linspace(0.5, 300.0, k), "memory": np.linspace(1.0, 24.0, n_dependent),
             "latency_memory": np.linspace(1.0, 10.0, n_dependent)}
    start = time.process_time()
    for name in ALL_ROUTERS:
        evaluate_seed(data.X, data.S, data.objects, data.categories, data.kinds, False,
                      lambda nm: make_router(nm, metric="dcd", profile="gso"), name, 50, scanner=None, costs=costs)
    return time.process_time() - start


def estimate(first: dict, again: dict, pilot: dict, full: dict, seed_s: float, pilot_seeds: int) -> list[tuple]:
    """(stage, pilot wall s, pilot CPU s, start-up s, cell, cells pilot, cells full, estimate from the wall s, estimate
    from the CPU s on WORKERS idle cores) per stage; a stage's start-up is its wall time with nothing to do."""
    rows = []
    scale = {"generate": ("views", pilot["views"], full["views"]),
             "reconstruct": ("reconstructions", pilot["dependent"] + pilot["invariant"], full["reconstructions"]),
             "score": ("distinct meshes", pilot["meshes"], full["meshes"]),
             "features": ("views", pilot["views"], full["views"]),
             "train": ("viewpoints", pilot["viewpoints"], full["viewpoints"]),
             "report": ("objects", pilot["objects"], full["objects"])}
    for stage_name, (cell, n_pilot, n_full) in scale.items():
        (wall, cpu), (wall_again, cpu_again) = first.get(stage_name, (0.0, 0.0)), again.get(stage_name, (0.0, 0.0))
        # two kinds of reconstruction cell with very different costs: each scales by its share
        factor = full["reconstruct_factor"] if stage_name == "reconstruct" else n_full / max(n_pilot, 1)
        by_wall = wall_again + max(wall - wall_again, 0.0) * factor
        by_cpu = wall_again + max(cpu - cpu_again, 0.0) * factor / WORKERS
        rows.append((stage_name, wall, cpu, wall_again, cell, n_pilot, n_full, by_wall, by_cpu))
    (wall, cpu), (wall_again, _) = first.get("evaluate", (0.0, 0.0)), again.get("evaluate", (0.0, 0.0))
    evaluate_full = wall_again + seed_s * SEEDS_FULL * EVAL_METRICS / WORKERS
    rows.append(("evaluate", wall, cpu, wall_again, "seed x metric", pilot_seeds * EVAL_METRICS,
                 SEEDS_FULL * EVAL_METRICS, evaluate_full, evaluate_full))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builtin", type=int, default=6)
    parser.add_argument("--ycb", type=int, default=6)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--data-dir", type=Path)
    parser.add_argument("--json", type=Path, help="write the figures here too")
    args = parser.parse_args()
    from flows.environment import configure_environment
    from warehouse import Warehouse

    data_dir = args.data_dir or Path(tempfile.mkdtemp(prefix="scout-pilot-"))
    configure_environment(data_dir)
    print(f"pilot: {args.builtin} builtin + {args.ycb} ycb-pip objects, {args.seeds} seeds, {WORKERS} workers, "
          f"data {data_dir}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    first, again = run_pilot(data_dir, args.builtin, args.ycb, args.seeds)
    wh = Warehouse(data_dir)
    pilot, per_model = pilot_counts(wh), model_seconds(wh)
    full = full_cells()
    n_dep = sum(1 for *_, invariant in per_model if not invariant)
    dep_full = full["views"] * n_dep  # every viewpoint-dependent model on every view
    inv_per_object = pilot["invariant"] / max(pilot["objects"], 1)
    dep_s = sum(s for _, _, s, _, invariant in per_model if s and not invariant)
    inv_s = sum(s for _, _, s, _, invariant in per_model if s and invariant)
    dep_factor = dep_full / max(pilot["dependent"], 1)
    inv_factor = full["objects"] / max(pilot["objects"], 1)
    # the reconstruct stage's time splits by the kinds' share of the model seconds measured in it
    full["reconstruct_factor"] = (dep_s * dep_factor + inv_s * inv_factor) / max(dep_s + inv_s, 1e-9)
    full["reconstructions"] = dep_full + round(inv_per_object * full["objects"])
    share = pilot["meshes"] / max(pilot["dependent"] + pilot["invariant"], 1)
    full["meshes"] = round(full["reconstructions"] * share)
    n_models = len({m for m, *_ in per_model})
    seed_s = evaluate_seed_seconds(full["objects"], full["views"] // full["objects"], 111, n_dep, n_models - n_dep)
    rows = estimate(first, again, pilot, full, seed_s, args.seeds)
    print(f"\nper model in the pilot (count, sum of wall s, failures): "
          + "; ".join(f"{m} {n} {s or 0:.0f} s {f} failed" for m, n, s, f, _ in per_model))
    print(f"pilot cells {pilot}; full {dict((k, v) for k, v in full.items() if k != 'reconstruct_factor')}")
    print(f"one seed of every router at the full shape: {seed_s:.1f} CPU s (one process, one thread)")
    print(f"\n{'stage':12s} {'pilot s':>8s} {'CPU s':>8s} {'start-up':>8s}  {'cell':16s} {'pilot':>7s} {'full':>7s} "
          f"{'by wall':>8s} {'by CPU':>8s}")
    total_wall = total_cpu = 0.0
    for stage_name, wall, cpu, start_up, cell, n_pilot, n_full, by_wall, by_cpu in rows:
        total_wall, total_cpu = total_wall + by_wall, total_cpu + by_cpu
        print(f"{stage_name:12s} {wall:8.1f} {cpu:8.1f} {start_up:8.1f}  {cell:16s} {n_pilot:7d} {n_full:7d} "
              f"{by_wall / 60:7.1f}m {by_cpu / 60:7.1f}m")
    print(f"{'total':12s} {first['total'][0]:8.1f} {first['total'][1]:8.1f} {again['total'][0]:8.1f}  {'':16s} "
          f"{'':7s} {'':7s} {total_wall / 60:7.1f}m {total_cpu / 60:7.1f}m (plus the catalog)")
    total = total_cpu
    if args.json:
        args.json.write_text(json.dumps({"first": first, "again": again, "pilot": pilot, "full": full,
                                         "per_model": per_model, "seed_s": seed_s, "rows": rows,
                                         "total_min": total / 60, "load": os.getloadavg()[0]}, indent=1))


if __name__ == "__main__":
    main()
