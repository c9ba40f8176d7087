"""Placement on a real `dask scheduler` with one plain CPU worker and one worker started with a made-up resource
(FAKEGPU=1, a stand-in for a GPU): a model that declares the resource runs only there, a resource no worker
offers is reported at plan time (skip with a warning, or stop), and both workers are default daemonic workers
(`dask worker ADDRESS` as Dask documents it), which run the isolated model process all the same."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Iterator

import pytest

from devtools.loopback import DaskProcessCluster

TETRAHEDRON_OBJ = "v 0 0 0\\nv 0.1 0 0\\nv 0 0.1 0\\nv 0 0 0.1\\nf 1 3 2\\nf 1 2 4\\nf 1 4 3\\nf 2 3 4\\n"
DEFAULT_WORKER = {"DASK_DISTRIBUTED__WORKER__DAEMON": "True"}  # Dask's default, which scout's own set-up changes


def logging_recipe(folder: Path, name: str, log: Path, resources: str = "") -> Path:
    """Test double: a model that writes a tetrahedron and logs which worker (SCOUT_TEST_WORKER) ran it."""
    code = (f"import os, sys; open({str(log)!r}, 'a').write(os.environ['SCOUT_TEST_WORKER'] + chr(10)); "
            f"open(sys.argv[1], 'w').write('{TETRAHEDRON_OBJ}')")
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\nversion = "1"\ncommand = ["{{python}}", "-c", {json.dumps(code)}, "{{out}}"]\n'
                    f'output = "{{workdir}}/mesh.obj"\n{resources}\n')
    return path


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, prefect_server) -> Iterator[DaskProcessCluster]:
    running = DaskProcessCluster(tmp_path_factory.mktemp("placement-logs"))
    try:
        running.start_scheduler()
        running.start_worker(env={**DEFAULT_WORKER, "SCOUT_TEST_WORKER": "cpu"})
        running.start_worker(resources={"FAKEGPU": 1}, env={**DEFAULT_WORKER, "SCOUT_TEST_WORKER": "fakegpu"})
        running.wait_for_workers(2)
        yield running
    finally:
        running.close()


@pytest.fixture(scope="module")
def warehouse(cluster, tmp_path_factory):
    """Two built-in objects with one view each, rendered on the cluster."""
    from flows.catalog import add_dataset
    from flows.generate import generate_flow
    from flows.run import run_flow
    from warehouse import Warehouse

    data_dir = tmp_path_factory.mktemp("placement") / "data"
    wh = Warehouse(data_dir)
    add_dataset(wh, "builtin", objects=2)
    run_flow(generate_flow, data_dir, cluster.address, protocols=["custom:45@30"], lightings=["flash"],
             width=48, height=48)
    return wh


def add(wh, path: Path) -> str:
    """What `scout models add --recipe` does: the warehouse keeps the recipe; workers get it with each cell."""
    from flows.pool import model_rows
    from scout.reconstruct.registry import register_recipe

    spec = register_recipe(path)
    wh.insert("models", model_rows([spec], added=True), on_conflict="update")
    return spec.name


def test_a_resource_bound_model_runs_only_on_the_worker_offering_it(cluster, warehouse, tmp_path):
    from flows.reconstruct import reconstruct_flow
    from flows.run import run_flow

    gpu_log, cpu_log = tmp_path / "fakegpu.log", tmp_path / "cpu.log"
    names = [add(warehouse, logging_recipe(tmp_path, "double-fakegpu", gpu_log, "resources = { FAKEGPU = 1 }")),
             add(warehouse, logging_recipe(tmp_path, "double-anywhere", cpu_log)), "support-extrude"]
    summary = run_flow(reconstruct_flow, warehouse.data_dir, cluster.address, models=names)
    assert summary["failures"] == [] and summary["failed"] == 0 and summary["computed"] == 2 * len(names), summary
    rows = warehouse.rows("SELECT model, status, error FROM reconstructions")
    assert all(status == "ok" for _, status, _ in rows), rows
    assert gpu_log.read_text().split() == ["fakegpu", "fakegpu"]  # one cell per view, both on the FAKEGPU worker
    assert len(cpu_log.read_text().split()) == 2
    # the stage ends the workers' model processes, so the stages after it get the workers' memory back
    assert summary["model_processes_closed"] >= 1
    assert model_processes(cluster.address) == {}


def model_processes(address: str) -> dict[str, int]:
    """Worker address -> how many model processes (`scout.reconstruct.serve`) it has, where it has any."""
    from distributed import Client

    def count() -> int:
        import psutil

        return sum("scout.reconstruct.serve" in " ".join(p.cmdline()) for p in psutil.Process().children())

    with Client(address, timeout=30) as client:
        return {w: n for w, n in client.run(count).items() if n}


def test_a_resource_no_worker_offers_is_said_at_plan_time(cluster, warehouse, tmp_path, caplog):
    from flows.reconstruct import MissingResourceWorkersError, reconstruct_flow
    from flows.run import run_flow

    name = add(warehouse, logging_recipe(tmp_path, "double-needs-tpu", tmp_path / "tpu.log",
                                         "resources = { FAKETPU = 2 }"))
    with caplog.at_level(logging.WARNING, logger="scout.progress"):
        skipped = run_flow(reconstruct_flow, warehouse.data_dir, cluster.address, models=[name, "support-extrude"])
    assert skipped["skipped"] == 2 and skipped["failures"] == [] and skipped["failed"] == 0
    assert "models ['double-needs-tpu'] need FAKETPU=2" in caplog.text
    assert "dask worker tcp://SCHEDULER:8786 --resources FAKETPU=2" in caplog.text
    with pytest.raises(MissingResourceWorkersError, match=r"--resources FAKETPU=2"):
        run_flow(reconstruct_flow, warehouse.data_dir, cluster.address, models=[name], missing_resources="stop")
    assert not (tmp_path / "tpu.log").exists()
    assert warehouse.rows("SELECT count(*) FROM reconstructions WHERE model = ?", [name])[0][0] == 0
