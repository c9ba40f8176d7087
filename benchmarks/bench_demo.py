"""`make demo` wall time from a fresh clone (set-up included) and on a second run, with the time per stage.

Clones this repository's HEAD into a temporary folder, runs `make demo` there twice and prints the stage
lines of each run (`scout demo` prints one per stage) beside the wall times. Set-up installs the pinned
set into the clone's own .venv from the configured package index (no cache is shared with this checkout).

    .venv/bin/python benchmarks/bench_demo.py [--keep] [--no-setup] [--quick]

--no-setup skips the clone and set-up: it runs this checkout's `scout demo` twice on a fresh data folder (add the
set-up time of a fresh clone, ~2-2.5 min of pip, for the fresh-clone figure). --quick does the same with a
demo-shaped pipeline small enough for `make bench` (8 built-in objects, 2 views at 64², two models, one seed).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAGE_LINE = re.compile(r"^\s*(catalog|generate|reconstruct|score|features|train|evaluate|report)\s+(\d+) computed"
                        r"(?: \((\d+) failed\))?\s+([\d.]+) s")


def children_cpu_s() -> float:
    """CPU seconds of every reaped descendant so far (a run's whole process tree once it has ended)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_make(clone: Path, target: str) -> tuple[float, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PREFECT_"))}
    start, cpu = time.perf_counter(), children_cpu_s()
    proc = subprocess.run(["make", target], cwd=clone, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    print(f"  make {target}: {wall:.1f} s wall, {children_cpu_s() - cpu:.1f} CPU s (all processes)", flush=True)
    if proc.returncode != 0:
        raise SystemExit(f"make {target} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return wall, proc.stdout + proc.stderr


QUICK_PIPELINE = ["pipeline", "--source", "builtin", "--objects", "8", "--protocol", "custom:35@30;60@120",
                  "--lighting", "flash", "--size", "64", "--models", "lathe,superquadric", "--metrics", "cd_l1,dcd",
                  "--eval-metrics", "dcd", "--routers", "knn,mean,oracle", "--seeds", "50"]


def timed_demo(data_dir: Path, command: list[str]) -> tuple[float, str]:
    """This checkout's `scout <command>` on ``data_dir`` (the --no-setup and --quick paths)."""
    start, cpu = time.perf_counter(), children_cpu_s()
    proc = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *command], cwd=REPO,
                          capture_output=True, text=True)
    print(f"  scout {command[0]}: {time.perf_counter() - start:.1f} s wall, {children_cpu_s() - cpu:.1f} CPU s "
          f"(all processes; / 2 cores = the wall time on an idle machine if they kept both busy)", flush=True)
    if proc.returncode != 0:
        raise SystemExit(f"scout demo failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return time.perf_counter() - start, proc.stdout + proc.stderr


def stage_lines(output: str) -> list[tuple[str, int, int, float]]:
    found = []
    for line in output.splitlines():
        match = STAGE_LINE.match(line)
        if match:
            found.append((match[1], int(match[2]), int(match[3] or 0), float(match[4])))
    return found


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", action="store_true", help="keep the clone (its path is printed)")
    parser.add_argument("--no-setup", action="store_true", help="this checkout's demo, no clone or set-up")
    parser.add_argument("--quick", action="store_true", help="this checkout, a demo-shaped pipeline of ~1 minute")
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="scout-bench-demo-"))
    clone = tmp / "scout"
    try:
        print(f"load average before {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        local = args.quick or args.no_setup
        if local:
            setup_s, command = 0.0, QUICK_PIPELINE if args.quick else ["demo"]
            first_s, first = timed_demo(tmp / "data", command)
            second_s, second = timed_demo(tmp / "data", command)
        else:
            subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
            print(f"fresh clone of {REPO} at {clone}")
            setup_s, _ = timed_make(clone, "setup")
            first_s, first = timed_make(clone, "demo")
            second_s, second = timed_make(clone, "demo")
        print(f"\nmake setup (fresh .venv): {setup_s:7.1f} s{'  (skipped)' if local else ''}")
        print(f"make demo, first run:     {first_s:7.1f} s   -> fresh clone to report: {setup_s + first_s:.1f} s "
              f"({(setup_s + first_s) / 60:.1f} min; target < 10 min)")
        print(f"make demo, second run:    {second_s:7.1f} s   (target < 60 s)\n")
        print(f"{'stage':12s} {'first: cells':>13s} {'failed':>7s} {'s':>8s}   {'second: cells':>13s} {'s':>8s}")
        again = {name: (cells, seconds) for name, cells, _, seconds in stage_lines(second)}
        for name, cells, failed, seconds in stage_lines(first):
            cells2, seconds2 = again.get(name, (0, float("nan")))
            print(f"{name:12s} {cells:13d} {failed:7d} {seconds:8.1f}   {cells2:13d} {seconds2:8.1f}")
    finally:
        if args.keep:
            print(f"kept {clone}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
