"""Soak: `scout pipeline` over the ycb-pip scans x gso15 x flash and surround x the whole model pool on 2 local
workers (not in CI: the full run takes many hours), reporting cells per minute over time, each Dask worker's
peak memory over time (its model processes included; flat means no leak), and the final row counts against
the counts the configuration must give.

Cells per minute come from the stages' progress lines (one every ~10 s per stage); memory is sampled every
--sample-s seconds from /proc through psutil. The run is `python -m cli pipeline` in a subprocess, as a user
runs it, on a fresh data directory (or --data-dir, to resume a stopped soak).

    PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_soak.py [--objects 78] [--quick]

--attach PID --log FILE watches a run started elsewhere (`scout benchmark-data ... > FILE 2>&1`) instead: the
same memory samples and cells per minute (the log followed as it grows), until that process ends.
"""

from __future__ import annotations

import argparse
import bisect
import csv
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"^  (\w+): (\d+)/(\d+) (\w+)")
QUICK = {"objects": 6, "protocol": "custom:35@30;75@210", "models": "superquadric,support-extrude,scanner-tsdf@16",
         "metrics": "cd_l2,dcd", "routers": "mean,knn", "seeds": "50-51", "size": 128}


def pipeline_args(args: argparse.Namespace) -> list[str]:
    quick = QUICK if args.quick else {}
    argv = ["pipeline", "--source", "ycb-pip", "--limit", str(quick.get("objects", args.objects)),
            "--protocol", quick.get("protocol", "gso15"), "--lighting", "flash,surround",
            "--size", str(quick.get("size", args.size)), "--eval-metrics", "dcd",
            "--routers", quick.get("routers", args.routers), "--seeds", quick.get("seeds", args.seeds),
            "--workers", str(args.workers)]
    for option in ("models", "metrics"):
        if option in quick:
            argv += [f"--{option}", quick[option]]
    return argv


def expected_counts(objects: int, views_per_object: int, models: list[tuple[str, str]], metrics: int) -> dict:
    """Rows the configuration must give: every view, every model on every view (view-invariant ones once per
    object), every metric on every reconstruction, features of every view."""
    views = objects * views_per_object
    dependent = sum(kind == "viewpoint_dependent" for _, kind in models)
    recons = views * dependent + objects * (len(models) - dependent)
    return {"objects": objects, "views": views, "reconstructions": recons, "scores": recons * metrics,
            "features": views, "router_runs": 1}


def worker_trees(cli: psutil.Process) -> dict[int, list[psutil.Process]]:
    """Each Dask worker process of the CLI (spawned by multiprocessing) with its descendants (model processes)."""
    out = {}
    try:
        children = cli.children(recursive=True)
    except psutil.Error:  # the CLI has exited (a sampler may look once more before it is stopped)
        return out
    for child in children:
        try:
            if "spawn_main" in " ".join(child.cmdline()) and child.parent().pid == cli.pid:
                out[child.pid] = [child, *child.children(recursive=True)]
        except psutil.Error:
            continue
    return out


def sample_memory(cli: psutil.Process, every_s: float, samples: list, stop: threading.Event) -> None:
    """Append (seconds since start, worker pid, RSS MB of the worker and its children) until ``stop``."""
    start = time.monotonic()
    while not stop.wait(every_s):
        for pid, tree in worker_trees(cli).items():
            rss = 0
            for proc in tree:
                try:
                    rss += proc.memory_info().rss
                except psutil.Error:
                    pass
            samples.append((time.monotonic() - start, pid, rss / 2**20))


def progress_event(line: str, start: float, events: list) -> None:
    """Append (seconds, stage, done, total) when ``line`` is a stage's progress line."""
    match = PROGRESS.match(line)
    if match:
        events.append((time.monotonic() - start, match[1], int(match[2]), int(match[3])))


def read_progress(stream, start: float, events: list, log) -> None:
    """progress_event for each line of ``stream``; copy every line to ``log``."""
    for line in stream:
        log.write(line)
        progress_event(line, start, events)


def follow_log(path: Path, start: float, events: list, pid: int) -> None:
    """read_progress on a log file another process is writing, until process ``pid`` ends."""
    with open(path, errors="replace") as stream:
        stream.seek(0, os.SEEK_END)
        while True:
            line = stream.readline()
            if line:
                progress_event(line, start, events)
            elif not psutil.pid_exists(pid):
                return
            else:
                time.sleep(1.0)


def rates(events: list, window_s: float) -> list[tuple[float, str, float]]:
    """(window end, stage, cells per minute in that window) from the progress events."""
    out, last = [], {}
    for t, stage, done, _ in events:
        t0, d0 = last.get(stage, (0.0, 0))
        if t - t0 >= window_s or done < d0:
            out.append((t, stage, (done - d0) / max(t - t0, 1e-9) * 60.0))
            last[stage] = (t, done)
    return out


def memory_trend(samples: list, events: list) -> dict[tuple[str, int], tuple[float, float, float]]:
    """Per (stage, worker): peak MB in the first third of its samples, in the last third, and overall. A stage is
    judged on its own: reconstruct holds model processes, score does not, so one trend over both says nothing."""
    stages = sorted((t, stage) for t, stage, _, _ in events)
    series = defaultdict(list)
    for t, pid, mb in samples:
        i = bisect.bisect_right(stages, (t, "\uffff")) - 1
        series[(stages[i][1] if i >= 0 else "start", pid)].append(mb)
    out = {}
    for key, values in series.items():
        third = max(1, len(values) // 3)
        out[key] = (max(values[:third]), max(values[-third:]), max(values))
    return out


def save_samples(path: Path, events: list, samples: list) -> None:
    """Every memory sample and progress event as CSV (kind, t_s, worker pid or stage, MB or cells done), so a
    plateau can be told from a slow leak afterwards."""
    with open(path, "w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(["kind", "t_s", "worker_or_stage", "value"])
        writer.writerows(("memory_mb", round(t, 1), pid, round(mb, 1)) for t, pid, mb in samples)
        writer.writerows(("cells_done", round(t, 1), stage, done) for t, stage, done, _ in events)
    print(f"samples written to {path}")


def print_figures(events: list, samples: list, window_s: float, sample_s: float) -> None:
    """The cells-per-minute table, its median per stage, and each worker's memory trend."""
    print(f"cells per minute, {window_s:.0f} s windows (from the progress lines):")
    print(f"{'t (s)':>8s}  {'stage':12s} {'cells/min':>10s}")
    per_stage = defaultdict(list)
    for t, stage, rate in rates(events, window_s):
        print(f"{t:8.0f}  {stage:12s} {rate:10.1f}")
        per_stage[stage].append(rate)
    print("median cells/min per stage: " + ", ".join(f"{s} {statistics.median(r):.1f}" for s, r in per_stage.items()))

    print(f"\npeak memory per stage and worker (worker + its model processes), {len(samples)} samples every "
          f"{sample_s} s:")
    print(f"{'stage':12s} {'worker pid':>10s} {'first third MB':>15s} {'last third MB':>14s} {'peak MB':>8s} "
          f"{'last/first':>10s}")
    for (stage, pid), (first, last, peak) in memory_trend(samples, events).items():  # in order of time
        print(f"{stage:12s} {pid:>10d} {first:15.0f} {last:14.0f} {peak:8.0f} {last / first:10.2f}")


def attach(pid: int, log: Path, sample_s: float, window_s: float, samples_out: Path | None) -> None:
    """Watch the running CLI ``pid`` (its output going to ``log``) until it ends, then print the figures."""
    cli = psutil.Process(pid)
    print(f"soak (attached): {' '.join(cli.cmdline()[1:])}\nload average before {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores", flush=True)
    events, samples, stop, start = [], [], threading.Event(), time.monotonic()
    sampler = threading.Thread(target=sample_memory, args=(cli, sample_s, samples, stop), daemon=True)
    sampler.start()
    follow_log(log, start, events, pid)
    stop.set()
    sampler.join(timeout=30)
    print(f"watched {time.monotonic() - start:.0f} s")
    print_figures(events, samples, window_s, sample_s)
    if samples_out is not None:
        save_samples(samples_out, events, samples)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=78, help="ycb-pip scans (78 = all)")
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--routers", default="all")
    parser.add_argument("--seeds", default="50-54")
    parser.add_argument("--sample-s", type=float, default=5.0, help="memory sampling interval")
    parser.add_argument("--window-s", type=float, default=60.0, help="cells-per-minute window")
    parser.add_argument("--data-dir", type=Path, default=None, help="resume or keep a soak's warehouse here")
    parser.add_argument("--quick", action="store_true", help="6 objects, 2 viewpoints, 3 fast models, 2 metrics")
    parser.add_argument("--attach", type=int, metavar="PID", help="watch this running scout command instead")
    parser.add_argument("--log", type=Path, help="with --attach: the file its output goes to")
    parser.add_argument("--samples-out", type=Path, help="write every memory sample and progress event here (CSV)")
    args = parser.parse_args(argv)
    if args.attach is not None:
        if args.log is None:
            parser.error("--attach needs --log FILE (where that command's output goes)")
        return attach(args.attach, args.log, args.sample_s, args.window_s, args.samples_out)
    if args.quick:
        args.window_s, args.sample_s = min(args.window_s, 20.0), min(args.sample_s, 2.0)
    from scout.render.camera import protocol_views
    from scout.reconstruct.registry import get_model, list_models
    from warehouse import Warehouse

    cli_args = pipeline_args(args)
    models = ([(n, get_model(n).spec.kind.value) for n in QUICK["models"].split(",")] if args.quick
              else [(s.name, s.kind.value) for s in list_models()])
    protocol = QUICK["protocol"] if args.quick else "gso15"
    metrics = len(QUICK["metrics"].split(",")) if args.quick else 7
    objects = QUICK["objects"] if args.quick else args.objects
    expected = expected_counts(objects, len(protocol_views(protocol)) * 2, models, metrics)
    print(f"soak: {' '.join(cli_args)}\nload average before {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    tmp = tempfile.TemporaryDirectory(prefix="scout-soak-") if args.data_dir is None else None
    data_dir = args.data_dir or Path(tmp.name) / "data"
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYOPENGL_PLATFORM": "egl"}
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *cli_args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    events, samples, stop = [], [], threading.Event()
    with open(data_dir.parent / "soak.log", "w") if data_dir.parent.is_dir() else open(os.devnull, "w") as log:
        readers = [threading.Thread(target=read_progress, args=(proc.stderr, start, events, log), daemon=True),
                   threading.Thread(target=sample_memory, args=(psutil.Process(proc.pid), args.sample_s, samples,
                                                                stop), daemon=True)]
        for thread in readers:
            thread.start()
        out = proc.stdout.read()
        proc.wait()
        stop.set()
        for thread in readers:
            thread.join(timeout=30)
    wall = time.monotonic() - start
    print(out)
    if proc.returncode != 0:
        print(f"pipeline exited with {proc.returncode}")

    print_figures(events, samples, args.window_s, args.sample_s)
    if args.samples_out is not None:
        save_samples(args.samples_out, events, samples)

    wh = Warehouse(data_dir, read_only=True)
    found = dict(zip(expected, wh.rows("SELECT " + ", ".join(f"(SELECT count(*) FROM {t})" for t in expected))[0]))
    failed = wh.rows("SELECT count(*) FROM reconstructions WHERE status <> 'ok'")[0][0]
    print(f"\nrows after {wall:.0f} s ({failed} reconstructions failed, stored as failures):")
    print(f"{'table':16s} {'expected':>9s} {'found':>9s}")
    for table, want in expected.items():
        print(f"{table:16s} {want:9d} {found[table]:9d}{'' if want == found[table] else '  MISMATCH'}")
    if tmp is not None:
        tmp.cleanup()
    if proc.returncode != 0 or found != expected:
        raise SystemExit(1)


if __name__ == "__main__":
    main(sys.argv[1:])
