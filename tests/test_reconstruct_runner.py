"""The model registry (built-ins, entry points, run-time registration) and the isolated runner."""

from __future__ import annotations

import importlib.metadata
import os
import signal
import time

import numpy as np
import pytest
import trimesh

from scout.errors import InvalidInputError
from scout.reconstruct import registry
from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.mesh_checks import InvalidMeshError, check_output_mesh
from scout.reconstruct.registry import (
    DuplicateModelError,
    PluginLoadError,
    get_model,
    list_models,
    model_source,
    register_model,
    reload_registry,
    unregister_model,
)
from scout.reconstruct.runner import IsolatedModelWorker, run_isolated

BUILTIN = {"lathe", "support-extrude", "mirror-complete", "superquadric"}


def _spec(name: str) -> ModelSpec:
    return ModelSpec(name=name, version="test", kind=ModelKind.VIEWPOINT_DEPENDENT, inputs=("rgb", "K", "cam_to_world"),
                     declared_costs={"latency_s": 0.0}, timeout_s=30.0)


class _TestModel(ViewpointModel):
    """Test-only model whose behaviour is picked by name; the child process rebuilds it from ``test_models``."""

    def __init__(self, name: str) -> None:
        self.spec = _spec(name)

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        behaviour = self.spec.name.removeprefix("test-")
        if behaviour == "box":
            return trimesh.creation.box([0.05, 0.05, 0.05])
        if behaviour == "raises":
            raise ReconstructionError("SfM registered 3/24 images")
        if behaviour == "hangs":
            time.sleep(600)
        if behaviour == "empty":
            return trimesh.Trimesh()
        if behaviour == "nan":
            box = trimesh.creation.box([0.05, 0.05, 0.05])
            return trimesh.Trimesh(np.where(box.vertices > 0, np.nan, box.vertices), box.faces, process=False)
        if behaviour == "exits":
            os._exit(3)
        if behaviour == "segfaults":
            os.kill(os.getpid(), signal.SIGSEGV)
        raise AssertionError(f"unknown test behaviour {behaviour}")


TEST_BEHAVIOURS = ("box", "raises", "hangs", "empty", "nan", "exits", "segfaults")


def test_models() -> list[ViewpointModel]:
    return [_TestModel(f"test-{b}") for b in TEST_BEHAVIOURS]


test_models.__test__ = False  # a factory, not a test


def plugin_models() -> ViewpointModel:
    return _TestModel("plugin-box")


@pytest.fixture(scope="module")
def test_registered():
    register_model(test_models)
    yield
    for behaviour in TEST_BEHAVIOURS:
        unregister_model(f"test-{behaviour}")


@pytest.fixture(scope="module")
def worker(test_registered):
    """One isolated child for the module's calls (a child's start-up costs about a second)."""
    with IsolatedModelWorker() as shared:
        yield shared


@pytest.fixture
def view() -> ViewInput:
    return ViewInput(rgb=np.zeros((8, 8, 3), np.uint8), K=np.eye(3), cam_to_world=np.eye(4))


# ---------------------------------------------------------------- registry


def fresh_registry(monkeypatch) -> None:
    """Make the next lookup load the registry again (reload_registry), restoring today's one after the test."""
    monkeypatch.setattr(registry, "_registry", registry._registry)
    reload_registry()


def test_builtins_are_listed_with_their_kind():
    specs = {spec.name: spec for spec in list_models()}
    assert BUILTIN <= set(specs)
    for name in BUILTIN:
        assert specs[name].kind is ModelKind.VIEWPOINT_DEPENDENT
        assert specs[name].version and "latency_s" in specs[name].declared_costs
        assert model_source(name).factory.startswith("scout.reconstruct.")


def test_unknown_model_lists_known_names():
    with pytest.raises(InvalidInputError, match="known models: .*lathe"):
        get_model("no-such-model")


def test_duplicate_name_is_refused(test_registered):
    with pytest.raises(DuplicateModelError, match="test-box"):
        register_model(test_models)
    with pytest.raises(DuplicateModelError, match="lathe"):
        register_model(lambda: _TestModel("lathe"))


def test_entry_point_plugins_are_loaded(monkeypatch):
    def fake_entry_points(group: str):
        assert group == "scout.models"
        return [importlib.metadata.EntryPoint(name="plugin", value=f"{__name__}:plugin_models", group=group)]

    monkeypatch.setattr(registry.importlib.metadata, "entry_points", fake_entry_points)
    fresh_registry(monkeypatch)
    assert get_model("plugin-box").spec.version == "test"
    assert model_source("plugin-box").factory == f"{__name__}:plugin_models"
    assert BUILTIN <= {s.name for s in list_models()}


def test_broken_entry_point_names_itself(monkeypatch):
    broken = importlib.metadata.EntryPoint(name="broken", value="no_such_scout_plugin:models", group="scout.models")
    monkeypatch.setattr(registry.importlib.metadata, "entry_points", lambda group: [broken])
    fresh_registry(monkeypatch)
    with pytest.raises(PluginLoadError, match="no_such_scout_plugin"):
        list_models()


def test_missing_builtin_module_is_skipped(monkeypatch, caplog):
    monkeypatch.setattr(registry, "_BUILTIN_FACTORIES",
                        ["scout.reconstruct.not_written_yet:models", "scout.reconstruct.lathe:models"])
    fresh_registry(monkeypatch)
    assert "lathe" in {s.name for s in list_models()}
    assert "not_written_yet" in caplog.text


def test_factory_returning_a_non_model_is_refused():
    with pytest.raises(PluginLoadError, match="returned a str"):
        register_model(lambda: "not a model")


# ---------------------------------------------------------------- mesh checks


@pytest.mark.parametrize("mesh, reason", [
    (trimesh.Trimesh(), "empty"),
    (trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "degenerate"),
    (trimesh.Trimesh(np.full((4, 3), np.nan), [[0, 1, 2], [0, 2, 3], [0, 1, 3], [1, 2, 3]], process=False), "non-finite"),
    (trimesh.creation.box([500.0, 1.0, 1.0]), "check its units"),
    ("a string", "expected trimesh.Trimesh"),
])
def test_check_output_mesh_refuses(mesh, reason):
    with pytest.raises(InvalidMeshError, match=reason):
        check_output_mesh(mesh)


def test_check_output_mesh_accepts_a_box():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    assert check_output_mesh(box) is box


# ---------------------------------------------------------------- isolated runner


def test_success_writes_the_mesh_and_measures_it(test_registered, view, tmp_path):
    out = tmp_path / "recon" / "box.ply"
    result = run_isolated("test-box", view, out, timeout_s=60)
    assert result.status == "ok" and result.error is None
    assert result.wall_s > 0 and result.peak_mem_mb > 0
    written = trimesh.load(out)
    assert len(written.faces) == 12 and written.is_watertight
    assert not list(out.parent.glob(".*tmp*"))  # no temporary file left beside it


@pytest.mark.parametrize("behaviour, message", [
    ("raises", "ReconstructionError: SfM registered 3/24 images"),
    ("empty", "InvalidMeshError: model returned an empty mesh"),
    ("nan", "non-finite vertices"),
    ("exits", "crashed the model process (exit code 3)"),
    ("segfaults", "killed by signal SIGSEGV"),
])
def test_failures_are_results(worker, view, tmp_path, behaviour, message):
    result = worker.run(f"test-{behaviour}", view, tmp_path / "out.ply", timeout_s=60)
    assert result.status == "failed"
    assert message in result.error
    assert not (tmp_path / "out.ply").exists()
    after = worker.run("test-box", view, tmp_path / "after.ply", timeout_s=60)  # the worker goes on
    assert after.status == "ok"


def test_hang_times_out_and_the_worker_restarts(worker, view, tmp_path):
    assert worker.run("test-box", view, tmp_path / "warm.ply", timeout_s=60).status == "ok"
    start = time.perf_counter()
    result = worker.run("test-hangs", view, tmp_path / "out.ply", timeout_s=1.0)
    assert result.status == "timeout" and "1 s limit" in result.error
    assert 1.0 <= result.wall_s < 3.0 and time.perf_counter() - start < 8.0
    assert result.peak_mem_mb > 0
    assert worker.run("test-box", view, tmp_path / "after.ply", timeout_s=60).status == "ok"


def test_payload_of_the_wrong_kind_fails_clearly(worker, tmp_path):
    result = worker.run("test-box", trimesh.creation.box(), tmp_path / "out.ply", timeout_s=60)
    assert result.status == "failed" and "needs a ViewInput" in result.error


def test_view_from_npz_file(worker, view, tmp_path):
    path = tmp_path / "view.npz"
    np.savez(path, **view.to_arrays())
    assert worker.run("test-box", path, tmp_path / "out.ply", timeout_s=60).status == "ok"


def test_models_a_child_cannot_import_are_refused(view, tmp_path):
    register_model(lambda: _TestModel("test-closure"))
    try:
        with pytest.raises(InvalidInputError, match="cannot import"):
            run_isolated("test-closure", view, tmp_path / "out.ply", timeout_s=5)
    finally:
        unregister_model("test-closure")


def test_model_process_is_replaced_after_max_calls(test_registered, view, tmp_path):
    with IsolatedModelWorker(max_calls=2) as worker:
        pids = []
        for i in range(5):
            assert worker.run("test-box", view, tmp_path / f"{i}.ply", timeout_s=60).status == "ok"
            pids.append(worker.pid)
        assert worker.starts == 3  # calls 1-2, 3-4, 5
        assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]
    with pytest.raises(InvalidInputError, match="max_calls"):
        IsolatedModelWorker(max_calls=0)
