"""Score-stage worker memory with and without returning freed heap pages to the OS after each task
(tasks/memory.py), side by side on the same work.

Two copies of a built warehouse (e.g. a soak's, whose reconstruction meshes they share by URI) lose the
registrations and scores of their first --objects objects; `scout score --workers 1` then rescores those in
each copy at the same time, one with SCOUT_RELEASE_MEMORY=0. Each worker's RSS is sampled every --sample-s
seconds; the figures are the lowest and the peak sample in each sixth of the stage (from its first progress
line to its last). Both copies must end with the
same scores, value for value: releasing memory must not change a number.

    .venv/bin/python benchmarks/bench_score_memory.py --from-warehouse DATA_DIR [--objects 12]
    .venv/bin/python benchmarks/bench_score_memory.py --quick  (builds a 6-scan warehouse first; rescores one object)

--serial N instead runs the warehouse's first N score tasks (the stage's own chunks, largest first) one after
the other in this process, without Prefect or Dask, and prints the RSS after each (after gc, then after releasing
free memory unless SCOUT_RELEASE_MEMORY=0) and the count of live Python objects: a leak of live objects grows
those, allocator retention only the first.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import duckdb
import psutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench_soak import REPO, pipeline_args, read_progress, sample_memory  # noqa: E402  (a script beside this one)
from soak_sixths import sixths  # noqa: E402

VARIANTS = {"released": "1", "kept": "0"}  # SCOUT_RELEASE_MEMORY


def rescore_copy(source: Path, target: Path, objects: int) -> int:
    """A copy of ``source``'s warehouse without the registrations and scores of its first ``objects`` objects
    (by name, among those with reconstructions); returns how many reconstructions lost their scores."""
    target.mkdir(parents=True)
    shutil.copy2(source / "warehouse.duckdb", target / "warehouse.duckdb")
    with duckdb.connect(str(target / "warehouse.duckdb")) as db:
        ids = [r[0] for r in db.execute(
            "SELECT DISTINCT o.object_id, o.name FROM objects o JOIN reconstructions r USING (object_id) "
            "ORDER BY o.name LIMIT ?", [objects]).fetchall()]
        recons = "SELECT recon_id FROM reconstructions WHERE list_contains(?, object_id)"
        db.execute(f"DELETE FROM scores WHERE recon_id IN ({recons})", [ids])
        db.execute(f"DELETE FROM registrations WHERE recon_id IN ({recons})", [ids])
        return db.execute(f"SELECT count(*) FROM ({recons})", [ids]).fetchone()[0]


def scores_of(data_dir: Path) -> dict:
    with duckdb.connect(str(data_dir / "warehouse.duckdb"), read_only=True) as db:
        return {(r, m, v): (x, f) for r, m, v, x, f in db.execute(
            "SELECT recon_id, metric, metric_version, value, failed FROM scores").fetchall()}


def _rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


def serial(data_dir: Path, tasks: int) -> None:
    """The first ``tasks`` score tasks of every reconstruction in ``data_dir``, in this process (see --serial)."""
    import gc
    from collections import defaultdict

    from flows.score import balanced_tasks
    from scout.metrics.registry import list_metrics
    from tasks.memory import release_free_memory
    from tasks.score import score_cells_of_object

    with duckdb.connect(str(data_dir / "warehouse.duckdb"), read_only=True) as db:
        objects = {r[0]: dict(zip(("object_id", "name", "mesh_uri", "units"), r)) for r in db.execute(
            "SELECT object_id, name, mesh_uri, units FROM objects WHERE valid").fetchall()}
        rows = db.execute("SELECT recon_id, object_id, status, mesh_uri, mesh_sha256 FROM reconstructions "
                          "ORDER BY recon_id").fetchall()
    metrics = [{"metric": m.name, "metric_version": m.version} for m in list_metrics()]
    plan = defaultdict(list)
    for recon_id, object_id, status, uri, sha in rows:
        plan[object_id].append({"recon_id": recon_id, "object_id": object_id, "status": status, "mesh_uri": uri,
                                "mesh_sha256": sha, "registration": None, "metrics": metrics})
    print(f"{'task':>4s} {'object':24s} {'cells':>5s} {'s':>6s} {'RSS after gc MB':>16s} "
          f"{'after release MB':>17s} {'python objects':>15s}")
    for i, (object_id, cells) in enumerate(balanced_tasks(dict(plan))[:tasks]):
        start = time.perf_counter()
        score_cells_of_object(objects[object_id], cells, 0)
        seconds = time.perf_counter() - start
        gc.collect()
        kept = _rss_mb()
        released = f"{_rss_mb():17.0f}" if release_free_memory() else f"{'(kept)':>17s}"
        print(f"{i:4d} {objects[object_id]['name']:24s} {len(cells):5d} {seconds:6.1f} {kept:16.0f} {released} "
              f"{len(gc.get_objects()):15d}", flush=True)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--from-warehouse", type=Path, metavar="DATA_DIR",
                        help="a scout data dir whose reconstructions are all scored (a soak's; --quick builds one)")
    parser.add_argument("--objects", type=int, default=12)
    parser.add_argument("--sample-s", type=float, default=5.0)
    parser.add_argument("--quick", action="store_true", help="one object (a smoke run of a minute or two)")
    parser.add_argument("--serial", type=int, metavar="TASKS", help="run this many score tasks in this process")
    args = parser.parse_args(argv)
    if args.from_warehouse is None:
        if not args.quick:
            parser.error("--from-warehouse DATA_DIR is needed (only --quick builds a small warehouse of its own)")
        with tempfile.TemporaryDirectory(prefix="scout-score-memory-source-") as tmp:
            args.from_warehouse = quick_warehouse(Path(tmp) / "data")
            return run(args)
    return run(args)


def quick_warehouse(data_dir: Path) -> Path:
    """The soak's --quick pipeline (6 ycb-pip scans, 2 viewpoints, 3 fast models, 2 metrics) into ``data_dir``."""
    quick = argparse.Namespace(quick=True, objects=6, size=128, routers="mean", seeds="50", workers=2)
    built = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *pipeline_args(quick)],
                           cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO), "PYOPENGL_PLATFORM": "egl"},
                           capture_output=True, text=True)
    if built.returncode != 0:
        raise SystemExit(f"the quick warehouse's pipeline failed:\n{built.stdout[-2000:]}\n{built.stderr[-3000:]}")
    return data_dir


def run(args: argparse.Namespace) -> None:
    if not (args.from_warehouse / "warehouse.duckdb").is_file():
        raise SystemExit(f"--from-warehouse {args.from_warehouse}: no warehouse.duckdb there")
    if args.serial:
        return serial(args.from_warehouse, args.serial)
    objects = 1 if args.quick else args.objects
    with tempfile.TemporaryDirectory(prefix="scout-score-memory-") as tmp:
        dirs = {v: Path(tmp) / v for v in VARIANTS}
        counts = {v: rescore_copy(args.from_warehouse, d, objects) for v, d in dirs.items()}
        print(f"{objects} objects, {counts['kept']} reconstructions rescored in each copy, 1 worker each, "
              f"both at once on {psutil.cpu_count()} cores")
        procs, samples, events, stop, threads = {}, {}, {}, threading.Event(), []
        start = time.monotonic()
        for v, d in dirs.items():
            env = {**os.environ, "PYTHONPATH": str(REPO), "SCOUT_RELEASE_MEMORY": VARIANTS[v]}
            procs[v] = subprocess.Popen([sys.executable, "-m", "cli", "--data-dir", str(d), "score", "--workers", "1"],
                                        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            samples[v], events[v] = [], []
            threads += [threading.Thread(target=sample_memory, daemon=True,
                                         args=(psutil.Process(procs[v].pid), args.sample_s, samples[v], stop)),
                        threading.Thread(target=read_progress, daemon=True,
                                         args=(procs[v].stderr, start, events[v], open(d / "score.log", "w")))]
        for thread in threads:
            thread.start()
        walls = {}
        for v, proc in procs.items():
            out = proc.stdout.read()
            if proc.wait() != 0:
                raise SystemExit(f"{v}: scout score failed:\n{out}\n{(dirs[v] / 'score.log').read_text()[-3000:]}")
            walls[v] = time.monotonic() - start
        stop.set()
        for v in VARIANTS:
            times = [t for t, *_ in events[v]]  # from the first progress line to the last
            low, high = (min(times), max(times)) if times and max(times) - min(times) > args.sample_s else (0, walls[v])
            parts = sixths([(t, mb) for t, _, mb in samples[v]], low, high)
            print(f"{v:9s} ({walls[v]:.0f} s): lowest by sixth {[round(min(p)) if p else None for p in parts]} MB, "
                  f"peak {[round(max(p)) if p else None for p in parts]} MB")
        same = scores_of(dirs["released"]) == scores_of(dirs["kept"])
        print(f"scores identical in both copies: {same}")
        if not same:
            raise SystemExit("releasing memory changed stored scores")


if __name__ == "__main__":
    main(sys.argv[1:])
