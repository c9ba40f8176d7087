"""Models that fail every way a real one can (crash, hang, write nothing, write a corrupt or 10^7-face mesh, flood
their output, allocate without bound): each becomes a failed/timeout row with a clear reason, the model process's
host survives, and a rerun completes. The misbehaving models are test doubles (tests/model_doubles.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import model_doubles
from scout.reconstruct.contract import ViewInput
from scout.reconstruct.registry import register_model, register_recipe, unregister_model
from scout.reconstruct.runner import IsolatedModelWorker


@pytest.fixture(scope="module")
def recipes(tmp_path_factory) -> list[Path]:
    return model_doubles.write_recipes(tmp_path_factory.mktemp("doubles"))


@pytest.fixture(scope="module")
def registered(recipes):
    for path in recipes:
        register_recipe(path)
    register_model(model_doubles.in_process_doubles)
    register_recipe(Path(__file__).resolve().parents[1] / "deploy" / "models" / "examples" / "depth-poisson.toml")
    yield
    for name in [*model_doubles.COMMANDS, "double-prints", "depth-poisson"]:
        unregister_model(name)


@pytest.fixture(scope="module")
def view() -> ViewInput:
    """A 48² view of a box, with depth and mask, as the pipeline hands it over."""
    from scout.render.backend import ObjectRenderer
    import trimesh

    box = trimesh.creation.box([0.06, 0.05, 0.08])
    box.apply_translation([0, 0, 0.04])
    with ObjectRenderer(box, 48, 48) as renderer:
        camera = renderer.camera_for(45.0, 30.0)
        rgb, depth, mask = renderer.render_camera(camera, "flash")
    return ViewInput(rgb=rgb, K=camera.K, cam_to_world=camera.cam_to_world, depth=depth, mask=mask)


@pytest.fixture(scope="module")
def worker(registered):
    with IsolatedModelWorker(threads=1, memory_limit_mb=model_doubles.MEMORY_LIMIT_MB) as shared:
        yield shared


@pytest.mark.parametrize("name", list(model_doubles.COMMANDS))
def test_each_fault_is_a_row_with_its_reason_and_the_worker_goes_on(worker, view, tmp_path, name):
    status, reason = model_doubles.REASONS[name]
    result = worker.run(name, view, tmp_path / "out.ply")
    assert (result.status, name) == (status, name), result.error
    assert reason in result.error and f"model {name!r}" in result.error, result.error
    assert not (tmp_path / "out.ply").exists()
    if name == "double-allocates":  # killed near the limit: its grandchild's memory was counted
        assert model_doubles.MEMORY_LIMIT_MB < result.peak_mem_mb < model_doubles.MEMORY_LIMIT_MB + 600
    after = worker.run("depth-poisson", view, tmp_path / "after.ply")
    assert after.status == "ok", after.error


def test_a_model_printing_on_stdout_cannot_corrupt_the_protocol(worker, view, tmp_path):
    starts = worker.starts
    result = worker.run("double-prints", view, tmp_path / "out.ply")
    assert result.status == "ok", result.error
    assert worker.starts == starts  # the same model process answered


def test_a_grandchilds_memory_is_counted(registered, view, tmp_path):
    """An external command is a grandchild of the caller: its 300 MB show in the run's peak."""
    path = model_doubles.write_recipes(tmp_path / "r")[0].with_name("double-holds.toml")
    path.write_text('name = "double-holds"\nversion = "1"\ncommand = ["{python}", "-I", "-c", "import sys, time;'
                    ' b = bytearray(300 * 2**20); time.sleep(0.5); open(sys.argv[1], \'w\').write(\'v 0 0 0\\\\nv 1 0'
                    ' 0\\\\nv 0 1 0\\\\nv 0 0 1\\\\nf 1 3 2\\\\nf 1 2 4\\\\nf 1 4 3\\\\nf 2 3 4\\\\n\')", "{out}"]\n'
                    'output = "{workdir}/mesh.obj"\n')
    register_recipe(path)
    try:
        with IsolatedModelWorker(threads=1) as fresh:
            result = fresh.run("double-holds", view, tmp_path / "out.ply")
    finally:
        unregister_model("double-holds")
    assert result.status == "ok", result.error
    assert result.peak_mem_mb > 300 and result.peak_gpu_mem_mb is None


def test_faults_through_the_reconstruct_flow_are_rows_and_a_rerun_completes(recipes, prefect_server, data_dir,
                                                                            monkeypatch):
    from flows.catalog import add_dataset
    from flows.generate import generate_flow
    from flows.pool import model_rows, select_models
    from flows.reconstruct import plan_reconstruct, reconstruct_flow
    from flows.run import run_flow
    from warehouse import Warehouse

    monkeypatch.setenv("SCOUT_MODEL_MEMORY_LIMIT_MB", str(model_doubles.MEMORY_LIMIT_MB))
    wh = Warehouse(data_dir)
    add_dataset(wh, "builtin", objects=1)
    run_flow(generate_flow, data_dir, None, 1, protocols=["custom:45@30"], lightings=["flash"], width=48, height=48)
    for path in recipes:  # as `scout models add --recipe` does
        wh.insert("models", model_rows([register_recipe(path)], added=True), on_conflict="update")
    names = [*model_doubles.COMMANDS, "support-extrude"]
    summary = run_flow(reconstruct_flow, data_dir, None, 1, models=names)
    assert summary["failures"] == [] and summary["computed"] == len(names)
    assert summary["failed"] == len(model_doubles.COMMANDS)  # the stage counts what failed
    rows = dict((m, (s, e)) for m, s, e in wh.rows("SELECT model, status, error FROM reconstructions"))
    assert rows["support-extrude"][0] == "ok"
    for name, (status, reason) in model_doubles.REASONS.items():
        assert rows[name][0] == status and reason in rows[name][1], (name, rows[name])
    assert plan_reconstruct(wh, select_models(names, wh)) == []  # nothing left to do: a rerun completes at once
    again = run_flow(reconstruct_flow, data_dir, None, 1, models=names, retry_failed=True)
    assert again["failures"] == [] and again["failed"] == len(model_doubles.COMMANDS)
    assert np.all([s for s, in wh.rows("SELECT count(*) FROM reconstructions")] == [len(names)])  # no duplicates
