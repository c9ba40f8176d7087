"""The report's figures drawn in process (what `scout report` does) against drawn as Prefect tasks on a warm
two-worker Dask cluster (what the pipeline's report stage does, its API and cluster already up), on one
warehouse, in one run: median seconds of each and their ratio, and the start-up that `scout report` would pay
for a cluster of its own. Every build must write the same page.

    PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_report.py [--data-dir DIR] [--repeats 3] [--quick]

Without --data-dir it builds the report test's toy warehouse (3 objects, 3 models) in a temporary folder.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def timed(build) -> tuple[float, bytes]:
    start = time.perf_counter()
    page = build()
    return time.perf_counter() - start, page.read_bytes()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, help="A warehouse to report on (default: the toy warehouse).")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="One repeat.")
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats

    from flows.environment import configure_environment, dask_task_runner, prefect_api, shared_cluster
    from report import build_report

    scratch = Path(tempfile.mkdtemp(prefix="bench-report-"))
    data_dir = args.data_dir
    if data_dir is None:
        sys.path.insert(0, str(REPO / "tests"))
        from test_report import build_test_warehouse

        data_dir = scratch / "data"
        build_test_warehouse(data_dir)
    configure_environment(data_dir)
    out = scratch / "out"

    def in_process():
        shutil.rmtree(out, ignore_errors=True)
        return build_report(data_dir, out)

    local = [timed(in_process) for _ in range(repeats)]
    start = time.perf_counter()
    with prefect_api(data_dir), shared_cluster(None, args.workers) as address:
        startup = time.perf_counter() - start
        from report.tasks import report_flow

        def as_tasks():
            shutil.rmtree(out, ignore_errors=True)
            flow = report_flow.with_options(task_runner=dask_task_runner(address=address))
            return Path(flow(data_dir=str(data_dir), out_dir=str(out))["path"])

        as_tasks()  # warm: the workers import the report's code once
        tasks = [timed(as_tasks) for _ in range(repeats)]
    pages = {page for _, page in local + tasks}
    shutil.rmtree(scratch, ignore_errors=True)
    if len(pages) != 1:
        raise SystemExit("the builds wrote different pages")
    local_s, tasks_s = statistics.median(t for t, _ in local), statistics.median(t for t, _ in tasks)
    print(f"report of {data_dir}: median of {repeats}")
    print(f"  in process              {local_s:8.2f} s")
    print(f"  tasks on {args.workers} warm workers  {tasks_s:8.2f} s   ({local_s / tasks_s:.2f}x the in-process speed)")
    print(f"  Prefect API + cluster start-up {startup:.2f} s (what `scout report` would add for its own cluster)")


if __name__ == "__main__":
    main()
