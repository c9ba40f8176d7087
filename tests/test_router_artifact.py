"""Router artifacts (round trip, tampered and foreign ones refused) and the robot runtime."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image
from safetensors.numpy import load_file, save_file

import scout.routing
from scout.errors import ArtifactError
from scout.features import get_extractor
from scout.ids import file_sha256
from scout.routing.base import InfeasibleCostsError, RetrainRequiredError
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.registry import ROUTERS, make_router
from scout.routing.runtime.artifact import ArtifactMeta, data_fingerprint, load_router, save_router
from scout.routing.runtime.artifact_checks import write_manifest

torch.set_num_threads(1)

QUICK = {"scout": {"epochs": 2}, "scout-nodc": {"epochs": 2}, "zooter": {"epochs": 2}, "routerdc": {"steps": 5},
         "mlp": {"epochs": 2}, "mf": {"epochs": 1}, "always": {"model": "model0"}}


@pytest.fixture(scope="module")
def data():
    return synthetic_scores(n_objects=20, views=6, d=16, seed=2)


def fitted(name, data, **overrides):
    router = make_router(name, **{**QUICK.get(name, {}), **overrides})
    return router.fit(data.X, data.S, data.objects, data.categories, data.kinds, False, seed=0, names=data.names)


def meta_for(data):
    return ArtifactMeta(feature_extractor="synthetic", feature_extractor_version="0", feature_dim=data.X.shape[1],
                        metric="dcd", training_fingerprint=data_fingerprint(data.X, data.S, data.objects))


@pytest.mark.parametrize("name", sorted(ROUTERS))
def test_round_trip_gives_identical_predictions(tmp_path, data, name):
    router = fitted(name, data)
    if name not in ("scout-nodc", "zooter", "routerdc", "always", "oracle"):
        router = router.with_view_invariant("laser", 0.01)
    path = save_router(router, tmp_path / "router", meta_for(data))
    loaded = load_router(path)
    assert loaded.router.names == router.names and loaded.meta == meta_for(data)
    if name == "oracle":
        np.testing.assert_array_equal(loaded.router.predict_utilities_oracle(data.S),
                                      router.predict_utilities_oracle(data.S))
    else:
        np.testing.assert_array_equal(loaded.router.predict_utilities(data.X), router.predict_utilities(data.X))
    document = json.loads((path / "router.json").read_text())
    assert document["router"]["name"] == name and document["arrays_sha256"] == file_sha256(str(path / "arrays.safetensors"))
    assert [m["kind"] for m in document["models"]][:4] == ["viewpoint_dependent"] * 4


def test_knn_and_view_invariant_estimators_round_trip(tmp_path, data):
    from scout.routing.view_invariant import ObjectKNNScore, ObjectRidgeScore

    router = make_router("scout", epochs=2, view_invariant="ridge").fit(
        data.X, data.S, data.objects, data.categories, data.kinds, False, names=data.names)
    router = router.with_view_invariant("photogrammetry", ObjectKNNScore(3, columns=list(range(8))).fit(
        data.X, data.S[:, 4], data.objects))
    loaded = load_router(save_router(router, tmp_path / "r", meta_for(data))).router
    np.testing.assert_array_equal(loaded.predict_utilities(data.X), router.predict_utilities(data.X))
    assert isinstance(loaded._scorers["scanner0"], ObjectRidgeScore)


@pytest.fixture()
def saved(tmp_path, data):
    return save_router(fitted("scout", data), tmp_path / "router", meta_for(data))


def test_tampered_arrays_are_refused(saved):
    arrays = saved / "arrays.safetensors"
    blob = bytearray(arrays.read_bytes())
    blob[-1] ^= 0xFF
    arrays.write_bytes(bytes(blob))
    with pytest.raises(ArtifactError, match="sha256.*modified"):
        load_router(saved)


def _rewrite(path, edit, rehash=True):
    """Edit router.json; ``rehash`` also rewrites the manifest, as someone who knows the format would."""
    document = json.loads((path / "router.json").read_text())
    edit(document)
    (path / "router.json").write_text(json.dumps(document))
    if rehash:
        write_manifest(path)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(schema="someone.else/1"), "not a scout router artifact"),
    (lambda d: d.update(schema_version=99), "schema version 99"),
    (lambda d: d["state"].update(router="bandit"), "unknown router 'bandit'"),
    (lambda d: d["state"].update(version="0"), "version '0'"),
    (lambda d: d.pop("state"), "lacks required field"),
    (lambda d: d["state"]["params"].update(colour="red"), "malformed|no hyper-parameters"),
    (lambda d: d["models"].reverse(), "does not match"),
])
def test_foreign_documents_are_refused(saved, edit, message):
    _rewrite(saved, edit)
    with pytest.raises(ArtifactError, match=message):
        load_router(saved)


def test_missing_arrays_are_refused(saved):
    arrays = load_file(str(saved / "arrays.safetensors"))
    arrays.pop("learned.z.coef")
    save_file(arrays, str(saved / "arrays.safetensors"))
    _rewrite(saved, lambda d: d.update(arrays_sha256=file_sha256(str(saved / "arrays.safetensors"))))
    with pytest.raises(ArtifactError, match="missing array 'z.coef'"):
        load_router(saved)


def test_missing_or_existing_paths(tmp_path, saved, data):
    with pytest.raises(ArtifactError, match="router.json is missing"):
        load_router(tmp_path)
    with pytest.raises(ArtifactError, match="already exists"):
        save_router(fitted("mean", data), saved, meta_for(data))
    save_router(fitted("mean", data), saved, meta_for(data), overwrite=True)
    assert load_router(saved).router.name == "mean"


# ------------------------------------------------------------------------------------------------ runtime
def _scene(colour, radius, size=96):
    yy, xx = np.mgrid[:size, :size] / size
    mask = ((yy - 0.5) / radius) ** 2 + ((xx - 0.5) / (radius * 0.8)) ** 2 < 1
    image = np.full((size, size, 3), 230, np.uint8)
    image[mask] = colour
    return image


@pytest.fixture(scope="module")
def image_router(tmp_path_factory):
    """A SCOUT router trained on handcrafted features of synthetic images whose scores depend on size."""
    extractor = get_extractor("handcrafted")
    rng = np.random.default_rng(0)
    X, S, objects, cats = [], [], [], []
    for obj in range(20):
        colour = rng.integers(20, 200, size=3)
        for view in range(5):
            radius = 0.1 + 0.06 * view + 0.01 * rng.random()
            X.append(extractor.extract(_scene(colour, radius)))
            small = radius < 0.22
            S.append([0.2 if small else 0.4, 0.4 if small else 0.2, 0.3, 0.35, 0.05])
            objects.append(f"o{obj}")
            cats.append(f"c{obj % 3}")
    names = ["hunyuan", "instant_mesh", "trellis", "triposr", "scanner"]
    kinds = ["viewpoint_dependent"] * 4 + ["view_invariant"]
    router = make_router("scout", T=0.1, lr=1e-2, epochs=30).fit(
        np.array(X), np.array(S), np.array(objects), np.array(cats), kinds, False, names=names)
    costs = {"hunyuan": {"latency_s": 30, "gpu_memory_gb": 6}, "instant_mesh": {"latency_s": 10, "gpu_memory_gb": 24},
             "trellis": {"latency_s": 10, "gpu_memory_gb": 16}, "triposr": {"latency_s": 0.5, "gpu_memory_gb": 6},
             "scanner": {"latency_s": 289, "gpu_memory_gb": 0}}
    meta = ArtifactMeta(feature_extractor=extractor.name, feature_extractor_version=extractor.version,
                        feature_dim=extractor.dim, metric="dcd", model_costs=costs)
    return save_router(router, tmp_path_factory.mktemp("artifact") / "scout-router", meta)


def test_runtime_routes_an_image_with_costs_and_budgets(image_router, tmp_path):
    runtime = scout.routing.load(image_router)
    assert runtime.models == ["hunyuan", "instant_mesh", "trellis", "triposr", "scanner"]
    Image.fromarray(_scene((150, 40, 40), 0.12)).save(tmp_path / "small.png")
    free = runtime.route(tmp_path / "small.png")
    assert free.model == "scanner"  # a perfect-ish scanner at zero cost wins
    decision = runtime.route(tmp_path / "small.png", costs={"latency_s": 0.001}, budgets={"gpu_memory_gb": 16})
    assert decision.model == "hunyuan"  # small objects: hunyuan is best; the scanner costs 0.289
    assert np.isinf(decision.costs_applied["instant_mesh"]) and decision.costs_applied["hunyuan"] == pytest.approx(0.03)
    assert decision.utilities["hunyuan"] > decision.utilities["instant_mesh"]
    big = _scene((150, 40, 40), 0.36)
    assert runtime.route(big, costs="latency_s=0.001").model == "instant_mesh"
    assert runtime.route(big, costs="latency_s=0.001,gpu_memory_gb<=16").model == "trellis"
    explicit = runtime.route(tmp_path / "small.png", costs={"hunyuan": np.inf, "scanner": np.inf})
    assert explicit.model not in ("hunyuan", "scanner")
    with pytest.raises(InfeasibleCostsError):
        runtime.route(tmp_path / "small.png", costs=[np.inf] * 5)


def test_runtime_adds_scanners_without_retraining(image_router):
    runtime = scout.routing.load(image_router)
    image = _scene((150, 40, 40), 0.12)
    base = runtime.route(image, costs={"scanner": np.inf})
    with_laser = runtime.route(image, costs="latency_s=0.001",
                               extra_scanners={"laser": {"score": 0.01, "costs": {"latency_s": 5.0, "gpu_memory_gb": 0}}})
    assert with_laser.model == "laser" and with_laser.costs_applied["laser"] == pytest.approx(0.005)
    for model in runtime.models[:4]:
        assert with_laser.utilities[model] == base.utilities[model]
    assert "laser" not in runtime.models  # the call did not change the loaded router


def test_runtime_checks_the_feature_extractor(image_router, tmp_path):
    _rewrite(image_router, lambda d: d["meta"].update(feature_extractor_version="0"))
    try:
        with pytest.raises(ArtifactError, match="trained on features"):
            scout.routing.load(image_router)
    finally:
        _rewrite(image_router, lambda d: d["meta"].update(feature_extractor_version="1"))


def test_coupled_artifacts_refuse_runtime_scanners(tmp_path, data):
    path = save_router(fitted("scout-nodc", data), tmp_path / "nodc",
                       ArtifactMeta(feature_extractor="handcrafted", feature_extractor_version="1"))
    runtime = scout.routing.load(path)
    with pytest.raises(RetrainRequiredError):
        runtime.route_features(data.X[0], extra_scanners={"laser": 0.0})


def test_runtime_imports_without_pipeline_packages():
    code = ("import sys, scout.routing; scout.routing.load; import scout.routing.runtime.route; "
            "bad = [m for m in ('prefect', 'duckdb', 'dask', 'sklearn', 'pandas', 'flows', 'tasks', 'warehouse') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_non_finite_metadata_is_refused_before_writing(tmp_path, data):
    meta = ArtifactMeta("synthetic", "0", model_costs={"model0": {"latency_s": float("nan")}})
    with pytest.raises(ArtifactError, match="finite"):
        save_router(fitted("mean", data), tmp_path / "r", meta)
    assert not any(tmp_path.iterdir())


def test_registry_model_names_with_configuration_train_and_round_trip(tmp_path, data):
    """Pool names such as scanner-tsdf@16 are model names, not paths: routers and artifacts accept them."""
    router = fitted("scout", data).with_view_invariant("scanner-tsdf@16", 0.01)
    loaded = load_router(save_router(router, tmp_path / "router", meta_for(data)))
    assert loaded.router.names[-1] == "scanner-tsdf@16"
    with pytest.raises(ValueError, match="not a valid model name"):
        router.with_view_invariant("../scanner", 0.01)


# ------------------------------------------------------------------------------------ whole-artifact integrity
@pytest.fixture()
def costed(tmp_path, data):
    """A kNN artifact whose models carry declared latencies (model0 the slowest)."""
    costs = {name: {"latency_s": 30.0 if name == "model0" else 1.0} for name in data.names}
    meta = ArtifactMeta(feature_extractor="synthetic", feature_extractor_version="0", feature_dim=data.X.shape[1],
                        metric="dcd", model_costs=costs)
    return save_router(fitted("knn", data), tmp_path / "costed", meta)


def _set_cost(model, value):
    def edit(d):
        d["meta"]["model_costs"][model]["latency_s"] = value
        next(m for m in d["models"] if m["name"] == model)["costs"]["latency_s"] = value
    return edit


def test_an_edited_cost_is_refused_whether_or_not_the_manifest_is_rewritten(costed):
    """The issue's finding: latency_s = -1000 in router.json was accepted and changed decisions."""
    assert (costed / "manifest.json").is_file()
    _rewrite(costed, _set_cost("model0", -1000), rehash=False)
    with pytest.raises(ArtifactError, match=r"router.json does not match its sha256 in manifest.json"):
        load_router(costed)
    write_manifest(costed)  # someone who rewrites the manifest too still meets the field checks
    with pytest.raises(ArtifactError, match=r"invalid field 'models.0.costs.latency_s'.*finite and >= 0, got -1000"):
        load_router(costed)


@pytest.mark.parametrize("edit, message", [
    (_set_cost("model1", float("inf")), "finite and >= 0"),
    (lambda d: d["meta"]["model_costs"]["model1"].update(latency_s=5.0), "differ from meta.model_costs"),
    (lambda d: d["meta"]["model_costs"].update({"ghost": {"latency_s": 1.0}}), "not in the model list"),
    (lambda d: d["models"][0].update(name="../../etc"), "not a valid model name"),
    (lambda d: d["models"][0].update(kind="teleporter"), "invalid field 'models.0.kind'"),
    (lambda d: d["meta"].update(feature_extractor="x; rm -rf /"), "invalid field 'meta.feature_extractor'"),
    (lambda d: d["meta"].update(feature_dim=3), "meta.feature_dim is 3"),
    (lambda d: d.update(arrays_file="../../other.safetensors"), "is not 'arrays.safetensors'"),
    (lambda d: d["meta"].update(colour="red"), "meta .*colour"),
])
def test_every_field_is_validated_on_load(costed, edit, message):
    _rewrite(costed, edit)
    with pytest.raises(ArtifactError, match=message):
        load_router(costed)


def _rewrite_arrays(path, change):
    arrays = load_file(str(path / "arrays.safetensors"))
    change(arrays)
    save_file(arrays, str(path / "arrays.safetensors"))
    _rewrite(path, lambda d: d.update(arrays_sha256=file_sha256(str(path / "arrays.safetensors"))))


def test_non_finite_or_misshapen_arrays_are_refused(costed):
    key = next(k for k, v in load_file(str(costed / "arrays.safetensors")).items() if v.dtype.kind == "f")
    _rewrite_arrays(costed, lambda a: a[key].reshape(-1).__setitem__(0, np.nan))
    with pytest.raises(ArtifactError, match="hold NaN or inf"):
        load_router(costed)
    _rewrite_arrays(costed, lambda a: a.update({key: np.zeros((2, 3), a[key].dtype)}))
    with pytest.raises(ArtifactError, match="the arrays do not fit the router"):
        load_router(costed)


def test_manifest_missing_or_pointing_outside_is_refused(costed, tmp_path):
    manifest = json.loads((costed / "manifest.json").read_text())
    (costed / "manifest.json").write_text(json.dumps({**manifest, "files": {**manifest["files"],
                                                                           "../../etc/passwd": "0" * 64}}))
    with pytest.raises(ArtifactError, match="not a safe path component"):
        load_router(costed)
    (costed / "manifest.json").unlink()
    with pytest.raises(ArtifactError, match="no manifest.json"):
        load_router(costed)


def test_a_pickle_disguised_as_an_artifact_is_never_unpickled(costed, tmp_path):
    import pickle

    marker = tmp_path / "unpickled"

    class Payload:
        def __reduce__(self):
            return (marker.touch, ())

    blob = pickle.dumps(Payload())
    (costed / "arrays.safetensors").write_bytes(blob)
    _rewrite(costed, lambda d: d.update(arrays_sha256=file_sha256(str(costed / "arrays.safetensors"))))
    with pytest.raises(ArtifactError, match="not a readable safetensors file"):
        load_router(costed)
    (costed / "router.json").write_bytes(blob)
    write_manifest(costed)
    with pytest.raises(ArtifactError, match="not valid JSON"):
        load_router(costed)
    assert not marker.exists()


def test_a_save_killed_mid_way_leaves_nothing_the_next_save_keeps(tmp_path, data):
    """kill -9 during save_router leaves .<name>.tmp-<pid> behind; the next save of that artifact removes it."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".router.tmp-{int(dead.stdout)}"
    (stale / "half").mkdir(parents=True)
    save_router(fitted("mean", data), tmp_path / "router", meta_for(data))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["router"]
