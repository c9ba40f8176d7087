"""Fault injection (issue 17): each fault either completes the run or stops it with a clear message, a rerun
completes, and the warehouse then holds exactly the expected rows (no duplicates, no orphans, no corrupt artifacts).

- `scout pipeline` killed with kill -9 in each stage in turn (generate, reconstruct, score, features, train,
  evaluate), each kill followed by the next run resuming: one warehouse, seven runs. After every kill no process of
  the CLI's (its Prefect server, its Dask workers, their children) outlives it, and every server it started listened
  on 127.0.0.1 only.
- A metric that raises on one cell and a memory-limited Dask worker that runs out of memory on another (a test
  plugin metric, scout_test_faults, registered through the scout.metrics entry points): the run completes, only the
  raising cell and the killed worker's task are missing, and a rerun computes exactly those.
(A Dask worker killed mid-task: tests/test_distributed.py, on a multi-process cluster.)
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import psutil
import pytest

from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]
OBJECTS, MODELS, SEEDS, ROUTERS = 6, ["superquadric", "support-extrude"], [50, 51, 52, 53], ["mean", "knn"]
PIPELINE = ["pipeline", "--source", "builtin", "--objects", str(OBJECTS), "--protocol", "custom:45@30",
            "--lighting", "flash", "--size", "48", "--models", ",".join(MODELS), "--metrics", "cd_l2",
            "--eval-metrics", "cd_l2", "--routers", ",".join(ROUTERS), "--seeds", "50-53", "--workers", "1"]
# What each kill waits for: a stage's first progress line (printed once its first task's rows are stored), or, for
# the one-task stages, Prefect reporting the stage's flow RUNNING.
KILL_AT = [("generate", "line"), ("reconstruct", "line"), ("score", "line"), ("features", "flow"),
           ("train", "flow"), ("evaluate", "line")]
STAGE_TIMEOUT_S = 420


def launch(data_dir: Path, api_url: str | None, address: str | None) -> subprocess.Popen:
    """`scout pipeline` on its own Prefect server and LocalCluster, or on the given ones."""
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    env.update(PYTHONPATH=str(REPO), **({"PREFECT_API_URL": api_url} if api_url else {}))
    cluster = ["--dask-address", address] if address else []
    return subprocess.Popen([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *PIPELINE, *cluster], cwd=REPO,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def progress_line(proc: subprocess.Popen, stage: str) -> tuple[int, int]:
    """Read stderr until '  <stage>: k/N ...' with k < N; returns (k, N)."""
    pattern = re.compile(rf"^  {stage}: (\d+)/(\d+) ")
    seen = []
    for line in proc.stderr:
        seen.append(line)
        match = pattern.match(line)
        if match and int(match[1]) < int(match[2]):
            return int(match[1]), int(match[2])
    raise AssertionError(f"the run ended (exit {proc.wait()}) before {stage} made progress: {''.join(seen)[-3000:]}")


def ended(proc: subprocess.Popen, what: str) -> AssertionError:
    return AssertionError(f"the run ended (exit {proc.wait()}) before {what}: {proc.stderr.read()[-3000:]}")


def flow_running(api_url: str, flow: str, since: float, proc: subprocess.Popen) -> str:
    """Poll Prefect's API until this run's ``flow`` (a stage) is RUNNING; returns the flow run's id."""
    import httpx

    query = {"flows": {"name": {"any_": [flow]}}, "flow_runs": {"state": {"type": {"any_": ["RUNNING"]}}},
             "sort": "START_TIME_DESC", "limit": 5}
    deadline = time.monotonic() + STAGE_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ended(proc, f"its {flow} flow ran")
        for run in httpx.post(f"{api_url}/flow_runs/filter", json=query, timeout=30).json():
            # runs killed by earlier tests stay RUNNING in the API: only one that started after this launch counts
            if run.get("start_time") and datetime.fromisoformat(run["start_time"]).timestamp() >= since:
                return run["id"]
        time.sleep(0.2)
    raise AssertionError(f"no {flow} flow RUNNING within {STAGE_TIMEOUT_S} s")


def listening(pids: list[int]) -> set[str]:
    """The local addresses the processes listen on (TCP)."""
    out = set()
    for pid in pids:
        try:
            out |= {c.laddr.ip for c in psutil.Process(pid).net_connections("tcp") if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return out


def session_processes(sid: int) -> list[psutil.Process]:
    found = []
    for proc in psutil.process_iter(["pid"]):
        try:
            if os.getsid(proc.pid) == sid:
                found.append(proc)
        except (ProcessLookupError, PermissionError):
            pass
    return found


def kill_and_wait_for_orphans(proc: subprocess.Popen, wait_s: float = 20.0) -> list[str]:
    """kill -9 the CLI alone (not its group, as a user or the OOM killer would) and return what outlives it."""
    sid = proc.pid  # start_new_session: the CLI leads its own session
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        left = session_processes(sid)
        if not left:
            return []
        time.sleep(0.5)
    leftovers = [" ".join(p.cmdline())[:160] for p in left if p.is_running()]
    for p in left:  # never leave them behind for the next test
        p.kill()
    return leftovers


def warehouse_problems(data_dir: Path) -> list[str]:
    """Orphan rows, registered temp files, and artifacts whose bytes differ from their recorded sha256."""
    from scout.ids import file_sha256
    from scout.routing.runtime.artifact import load_router
    from tasks.artifacts import read_png

    wh = Warehouse(data_dir, read_only=True)
    problems = []
    orphans = {
        "views without object": "SELECT count(*) FROM views v ANTI JOIN objects o USING (object_id)",
        "reconstructions without view": "SELECT count(*) FROM reconstructions r WHERE r.view_id IS NOT NULL AND"
                                        " r.view_id NOT IN (SELECT view_id FROM views)",
        "scores without reconstruction": "SELECT count(*) FROM scores s ANTI JOIN reconstructions r USING (recon_id)",
        "registrations without reconstruction":
            "SELECT count(*) FROM registrations g ANTI JOIN reconstructions r USING (recon_id)",
        "features without view": "SELECT count(*) FROM features f ANTI JOIN views v USING (view_id)",
        "evaluations without run": "SELECT count(*) FROM evaluations e ANTI JOIN evaluation_runs r USING (run_id)",
    }
    problems += [name for name, sql in orphans.items() if wh.rows(sql)[0][0]]
    files = [(uri, sha, "pixels") for uri, sha in wh.rows("SELECT image_uri, image_sha256 FROM views")]
    files += [(uri, sha, "file") for uri, sha in wh.rows("SELECT mesh_uri, mesh_sha256 FROM reconstructions"
                                                         " WHERE mesh_uri IS NOT NULL")]
    for uri, sha, hashed in files:  # a view records the sha256 of its pixels, a reconstruction of its file
        path = Path(uri.removeprefix("file://"))
        if ".tmp-" in path.name or not path.is_file():
            problems.append(f"artifact {path} missing or temporary")
            continue
        actual = file_sha256(str(path)) if hashed == "file" else hashlib.sha256(read_png(uri).tobytes()).hexdigest()
        if actual != sha:
            problems.append(f"artifact {path} does not match its sha256")
    for (uri,) in wh.rows("SELECT artifact_uri FROM router_runs"):
        load_router(uri.removeprefix("file://"))  # raises on a half-written or damaged artifact
    return problems


def counts(data_dir: Path) -> dict[str, int]:
    """Rows per table, and the seeds with evaluation rows (evaluate's progress counts seeds)."""
    wh = Warehouse(data_dir, read_only=True)
    tables = ("objects", "views", "reconstructions", "scores", "features", "router_runs", "evaluations")
    found = dict(zip(tables, wh.rows("SELECT " + ", ".join(f"(SELECT count(*) FROM {t})" for t in tables))[0]))
    return {**found, "seeds": wh.rows("SELECT count(DISTINCT seed) FROM evaluations")[0][0]}


@pytest.fixture(scope="module")
def chain(tmp_path_factory, prefect_server) -> dict:
    """The pipeline killed once in every stage, then run to the end; what each kill saw, recorded. The first run
    starts its own Prefect server and LocalCluster (which must die with it); the others share the session's server
    and one warm worker, as runs against a lasting cluster do (a killed run's tasks finish there unseen)."""
    from distributed import LocalCluster

    from flows.environment import local_cluster_kwargs

    data_dir = tmp_path_factory.mktemp("faults") / "data"
    record: dict = {"kills": [], "data_dir": data_dir}
    with LocalCluster(**local_cluster_kwargs(1)) as shared:
        for stage, trigger in KILL_AT:
            record["kills"].append(kill_in(stage, trigger, data_dir, None if stage == "generate" else prefect_server,
                                           None if stage == "generate" else shared.scheduler_address))
        final = launch(data_dir, prefect_server, shared.scheduler_address)
        _, err = final.communicate(timeout=1200)
    record.update(final_code=final.returncode, final_err=err, counts=counts(data_dir),
                  problems=warehouse_problems(data_dir))
    return record


def kill_in(stage: str, trigger: str, data_dir: Path, api: str | None, address: str | None) -> dict:
    """One run killed with kill -9 once ``trigger`` shows it inside ``stage``; what the kill left, recorded."""
    since = time.time()
    proc = launch(data_dir, api, address)
    seen = progress_line(proc, stage) if trigger == "line" else flow_running(api, stage, since, proc)
    pids = [proc.pid] + [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    kill = {"stage": stage, "seen": seen, "listening": listening(pids), "orphans": kill_and_wait_for_orphans(proc)}
    return {**kill, "counts": counts(data_dir), "problems": warehouse_problems(data_dir)}


def test_every_kill_keeps_finished_tasks_and_leaves_no_process(chain):
    stored = {"generate": "views", "reconstruct": "reconstructions", "score": "scores", "evaluate": "seeds"}
    for kill in chain["kills"]:
        assert kill["orphans"] == [], kill  # Prefect server, Dask workers and model processes died with the CLI
        assert kill["problems"] == [], kill
        if kill["stage"] in stored:  # what the progress line counted as done was stored before the kill
            done, _ = kill["seen"]
            assert kill["counts"][stored[kill["stage"]]] >= done, kill
    assert [k["stage"] for k in chain["kills"]] == [s for s, _ in KILL_AT]


def test_servers_the_cli_started_listened_on_loopback_only(chain):
    generate = chain["kills"][0]  # that run started its own Prefect server and its LocalCluster
    assert generate["listening"] and generate["listening"] <= {"127.0.0.1"}, generate["listening"]
    assert all(k["listening"] <= {"127.0.0.1"} for k in chain["kills"])


def test_the_run_after_the_kills_completes_with_exactly_the_expected_rows(chain):
    assert chain["final_code"] == 0, chain["final_err"][-3000:]
    assert chain["problems"] == []
    n = chain["counts"]
    assert n["objects"] == OBJECTS and n["views"] == OBJECTS and n["features"] == OBJECTS
    assert n["reconstructions"] == OBJECTS * len(MODELS) and n["scores"] == OBJECTS * len(MODELS)
    assert n["router_runs"] == 1
    wh = Warehouse(chain["data_dir"], read_only=True)
    pairs = wh.rows("SELECT router, seed, count(*) FROM evaluations GROUP BY ALL ORDER BY ALL")
    assert [(r, s) for r, s, _ in pairs] == [(r, s) for r in sorted(ROUTERS) for s in SEEDS]
    assert len({c for _, _, c in pairs}) == 1  # every (router, seed) has the same rows: none half-stored
    assert wh.rows("SELECT count(DISTINCT run_id) FROM evaluation_runs")[0][0] == 1


def test_every_artifact_path_resolves_inside_the_artifact_root(chain):
    data_dir = chain["data_dir"]
    root = (data_dir / "artifacts").resolve()
    wh = Warehouse(data_dir, read_only=True)
    columns = {"views": ("image_uri", "depth_uri", "mask_uri"), "reconstructions": ("mesh_uri",),
               "router_runs": ("artifact_uri",), "objects": ("mesh_uri",)}  # builtin meshes live in the store too
    uris = wh.rows(" UNION ALL ".join(f"SELECT {c} FROM {t}" for t, cs in columns.items() for c in cs))
    paths = [Path(u.removeprefix("file://")).resolve() for (u,) in uris if u]
    assert paths and all(root in p.parents for p in paths), [p for p in paths if root not in p.parents][:3]


# ------------------------------------------------------------------------ a metric that raises, a worker's OOM
@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> Path:
    """The scout_test_faults plugin installed as a distribution on a path (its dist-info names the entry point)."""
    site = tmp_path_factory.mktemp("site")
    info = site / "scout_test_faults-0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: scout-test-faults\nVersion: 0\n")
    (info / "entry_points.txt").write_text("[scout.metrics]\ntest_fault_cd = scout_test_faults:FaultInjectingChamfer\n")
    return site


@pytest.fixture(scope="module")
def memory_limited_cluster(plugin, tmp_path_factory):
    """A one-worker LocalCluster whose nanny kills the worker past 1.5 GB, which the plugin can see."""
    import dask
    from distributed import LocalCluster

    control = tmp_path_factory.mktemp("faults-control") / "faults.json"
    control.write_text("{}")
    paths = [str(plugin), str(REPO / "tests" / "plugins")]
    sys.path[:0] = paths  # spawned workers start with this sys.path, where the plugin's entry point is found
    env = {"SCOUT_TEST_FAULTS": str(control), "OMP_NUM_THREADS": "1"}
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # the first death fails the task
            with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, memory_limit="1.5GB",
                              host="127.0.0.1", dashboard_address=None, env=env) as cluster:
                yield cluster.scheduler_address, control
    finally:
        for path in paths:
            sys.path.remove(path)


def test_a_raising_metric_and_an_out_of_memory_worker_lose_only_their_cells(chain, memory_limited_cluster, plugin,
                                                                            tmp_path):
    import trimesh

    from flows.run import run_flow
    from flows.score import score_flow
    from scout.metrics.registry import list_metrics, register_metric
    from tasks.artifacts import read_bytes

    from scout_test_faults import FaultInjectingChamfer

    if "test_fault_cd" not in {m.name for m in list_metrics(include_opt_in=True)}:
        register_metric(FaultInjectingChamfer())  # this process loaded the registry before the plugin was on the path
    address, control = memory_limited_cluster
    data_dir = tmp_path / "data"
    shutil.copytree(chain["data_dir"], data_dir)
    wh = Warehouse(data_dir)
    cells = {}
    for recon_id, object_id, uri in wh.rows("SELECT recon_id, object_id, mesh_uri FROM reconstructions"
                                            " WHERE status = 'ok' ORDER BY recon_id"):
        import io

        mesh = trimesh.load(io.BytesIO(read_bytes(uri)), file_type="ply", process=False, force="mesh")
        cells[recon_id] = (object_id, [len(mesh.vertices), len(mesh.faces)])
    unique = [r for r, (_, key) in cells.items() if [k for _, k in cells.values()].count(key) == 1]
    raising = unique[0]
    hog = next(r for r in unique if cells[r][0] != cells[raising][0])  # in another object's task
    control.write_text(json.dumps({"raise": [cells[raising][1]], "oom": [cells[hog][1]]}))
    faulty = run_flow(score_flow, data_dir, dask_address=address, metrics=["test_fault_cd"])
    # a dying worker fails the tasks it held (the hog's, and any queued behind it there: Dask sends a worker more
    # tasks than it runs at once), and only those
    names = dict(wh.rows("SELECT name, object_id FROM objects"))
    killed = {names[line.split(":", 1)[0]] for line in faulty["failures"] if "KilledWorker" in line}
    assert cells[hog][0] in killed and all("died running it" in line for line in faulty["failures"]
                                           if "KilledWorker" in line), faulty["failures"]
    lost = {r for r, (oid, _) in cells.items() if oid in killed}
    if raising not in lost:
        assert any("InjectedFault" in line and raising in line for line in faulty["failures"]), faulty["failures"]
    in_killed = wh.rows("SELECT count(*) FROM reconstructions WHERE list_contains(?, object_id)", [sorted(killed)])
    assert faulty["failed"] == len({raising} - lost) + in_killed[0][0], faulty
    stored = {r for (r,) in wh.rows("SELECT recon_id FROM scores WHERE metric = 'test_fault_cd'")}
    assert stored == set(cells) - {raising} - lost  # everything else landed

    control.write_text("{}")
    rerun = run_flow(score_flow, data_dir, dask_address=address, metrics=["test_fault_cd"])
    assert rerun["failures"] == [] and rerun["computed"] == faulty["failed"]
    rows = wh.rows("SELECT recon_id, count(*) FROM scores WHERE metric = 'test_fault_cd' GROUP BY 1")
    assert sorted(r for r, _ in rows) == sorted(cells) and {c for _, c in rows} == {1}


def test_failed_counts_count_what_failed(chain, tmp_path):
    """evaluate printed "0 failed" beside failed seeds (the count was hard-coded); features counted nothing either.
    Both flows run here on Prefect's default in-process task runner."""
    from flows.evaluate import evaluate_flow
    from flows.features import features_flow

    data_dir = tmp_path / "data"
    shutil.copytree(chain["data_dir"], data_dir)
    wh = Warehouse(data_dir)
    seeds = evaluate_flow(data_dir=str(data_dir), metric="cd_l2", routers=["always:nope"], seeds=[60, 61],
                          families=[])
    assert seeds["failed"] == 2 and seeds["computed"] == 0
    assert [line.split(":")[0] for line in seeds["failures"]] == ["seed 60", "seed 61"]
    assert "always: model 'nope' is not one of the columns" in seeds["failures"][0]

    wh.execute("DELETE FROM features")
    (uri,) = wh.rows("SELECT image_uri FROM views ORDER BY view_id LIMIT 1")[0]
    Path(uri.removeprefix("file://")).unlink()  # a view whose image went missing after it was stored
    views = features_flow(data_dir=str(data_dir))
    assert views["failed"] == OBJECTS and views["computed"] == 0  # the one task held every view
    assert len(views["failures"]) == 1 and views["failures"][0].startswith("views 0-5: ")
