"""Cells per minute of the whole pipeline (generate, reconstruct, score, features) on ycb-pip objects, with
1 and 2 local Dask workers and with a two-worker loopback cluster (`dask scheduler` + 2 `dask worker`
processes), measured in one run on fresh warehouses. Every configuration must produce the same rows.

A cell is a row a stage computes: a view, a reconstruction, a (reconstruction, metric) score, a feature
vector. Start-up of the Prefect API and of the cluster is timed apart from the stages.

    PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_pipeline.py [--objects 6] [--quick]
    PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_pipeline.py --score-clusters   # score: local vs loopback
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from devtools.loopback import dask_processes
from flows.pipeline import PipelineConfig, run_pipeline
from flows.environment import prefect_api
from scout.reconstruct.registry import list_models
from warehouse import Warehouse

STAGES = ("generate", "reconstruct", "score", "features")
PROTOCOL = "custom:35@30;75@210"  # the demo's two gso15 views


def run_config(label: str, data_dir: Path, config: PipelineConfig, address: str | None, workers: int) -> dict:
    start = time.perf_counter()
    summaries = run_pipeline(data_dir, config, dask_address=address, workers=workers)
    wall = time.perf_counter() - start
    stages = {s["stage"]: s for s in summaries}
    failures = [line for s in summaries for line in s.get("failures", [])]
    if failures:
        raise SystemExit(f"{label}: tasks failed: {failures[:3]}")
    rows = Warehouse(data_dir, read_only=True).rows(
        "SELECT (SELECT count(*) FROM views), (SELECT count(*) FROM reconstructions), (SELECT count(*) FROM scores),"
        " (SELECT count(*) FROM features)")[0]
    return {"label": label, "wall": wall, "stages": stages, "rows": rows}


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=6, help="ycb-pip objects (78 = the whole set)")
    parser.add_argument("--quick", action="store_true", help="2 objects, two fast models, two metrics (a smoke run)")
    args = parser.parse_args(argv)
    objects = 2 if args.quick else args.objects
    models = (["superquadric", "support-extrude"] if args.quick
              else [s.name for s in list_models() if not s.name.startswith("photogrammetry")])
    config = PipelineConfig(datasets=[{"source": "ycb-pip", "limit": objects}], protocols=[PROTOCOL],
                            lightings=["flash"], size=128, models=models,
                            metrics=["cd_l2", "dcd"] if args.quick else None,
                            stages=("catalog", *STAGES))
    print(f"ycb-pip objects: {objects}; protocol {PROTOCOL}, flash, 128^2; models {', '.join(models)}; "
          f"metrics {'cd_l2, dcd' if args.quick else 'all seven'}; load average before "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    results = []
    with tempfile.TemporaryDirectory(prefix="scout-bench-pipeline-") as tmp:
        root = Path(tmp)
        (root / "logs").mkdir()
        with prefect_api(root / "api"):  # one loopback API for all three; the cluster's workers inherit its URL
            results.append(run_config("local, 1 worker", root / "local1", config, None, 1))
            results.append(run_config("local, 2 workers", root / "local2", config, None, 2))
            start = time.perf_counter()
            with dask_processes(root / "logs", workers=2) as cluster:
                cluster_start = time.perf_counter() - start
                results.append(run_config("loopback cluster, 2 workers", root / "cluster", config,
                                          cluster.address, 2))
    if len({r["rows"] for r in results}) != 1:
        raise SystemExit(f"configurations computed different row counts: {[r['rows'] for r in results]}")
    print(f"rows per configuration (views, reconstructions, scores, features): {results[0]['rows']}; "
          f"loopback cluster start-up {cluster_start:.1f} s (not counted)\n")
    header = f"{'configuration':28s} " + " ".join(f"{s + ' cells/min':>22s}" for s in STAGES)
    print(header + f" {'all cells/min':>14s} {'stage s':>8s}")
    base = None
    for r in results:
        seconds = {s: r["stages"][s]["seconds"] for s in STAGES}
        cells = {s: r["stages"][s]["computed"] for s in STAGES}
        total_s = sum(seconds.values())
        rate = 60 * sum(cells.values()) / total_s
        base = base or rate
        print(f"{r['label']:28s} " + " ".join(f"{60 * cells[s] / seconds[s]:13.1f} ({seconds[s]:5.1f} s)"
                                               for s in STAGES)
              + f" {rate:14.1f} {total_s:8.1f}   x{rate / base:.2f}")
    recon_rates = [60 * r["stages"]["reconstruct"]["computed"] / r["stages"]["reconstruct"]["seconds"] for r in results]
    print(f"\nspeed-up over 1 worker: reconstruct x{recon_rates[1] / recon_rates[0]:.2f} (local 2), "
          f"x{recon_rates[2] / recon_rates[0]:.2f} (cluster); median stage rate ratio local 2 / local 1: "
          f"x{statistics.median(results[1]['stages'][s]['computed'] / results[1]['stages'][s]['seconds'] / (results[0]['stages'][s]['computed'] / results[0]['stages'][s]['seconds']) for s in STAGES):.2f}")


def score_clusters(objects: int, rounds: int) -> None:
    """The score stage alone on one reconstructed warehouse, alternating a LocalCluster and the loopback cluster
    (two workers each, both started before their run and kept warm across rounds): stage seconds per round."""
    import shutil

    models = [s.name for s in list_models() if not s.name.startswith("photogrammetry")]
    base = PipelineConfig(datasets=[{"source": "ycb-pip", "limit": objects}], protocols=[PROTOCOL],
                          lightings=["flash"], size=128, models=models, stages=("catalog", "generate", "reconstruct"))
    score_only = PipelineConfig(datasets=base.datasets, models=models, stages=("score",))
    seconds: dict[str, list[float]] = {"local": [], "loopback": []}
    with tempfile.TemporaryDirectory(prefix="scout-bench-score-") as tmp:
        root = Path(tmp)
        (root / "logs").mkdir()
        with prefect_api(root / "api"):
            run_pipeline(root / "base", base, workers=2)
            from distributed import LocalCluster

            from flows.environment import local_cluster_kwargs

            with LocalCluster(**local_cluster_kwargs(2)) as local, dask_processes(root / "logs", 2) as loopback:
                for index in range(rounds):
                    for label, address in (("local", local.scheduler_address), ("loopback", loopback.address)):
                        data = root / f"{label}-{index}"
                        data.mkdir()
                        shutil.copy(root / "base" / "warehouse.duckdb", data)  # meshes stay in base's artifacts
                        summary = run_pipeline(data, score_only, dask_address=address, workers=2)[0]
                        seconds[label].append(summary["seconds"])
                        print(f"  round {index} {label:8s} score {summary['seconds']:6.1f} s "
                              f"({summary['computed']} scores)", flush=True)
    local, loop = statistics.median(seconds["local"]), statistics.median(seconds["loopback"])
    print(f"score stage, median over {rounds} alternating rounds: LocalCluster {local:.1f} s, loopback cluster "
          f"{loop:.1f} s (x{loop / local:.2f}); load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    if "--score-clusters" in sys.argv:
        score_clusters(objects=2, rounds=3)
    else:
        main(sys.argv[1:])
