"""Released SCOUT .npz <-> warehouse: exact round trip, training matrix, idempotence, all-or-nothing on bad input,
and imported versions never hiding the pipeline's."""

import json

import numpy as np
import pytest

from scout.errors import InvalidInputError
from scout.ids import object_id, recon_id, view_id
from scout.metrics.registry import get_metric
from scout.reconstruct.registry import get_model
from warehouse import Warehouse
from warehouse.matrix import available_extractors, default_extractor, load_training_data, resolve_extractor
from warehouse.npz.format import MODEL_NAMES, NpzFormatError
from warehouse.npz.io import IMPORT_METRICS, export_categories, export_npz, import_npz, imported_rows

TABLES = ("datasets", "objects", "views", "models", "reconstructions", "metrics", "scores", "features")
SUFFIXES = ("_flash2", "_surround2", "_realistic")


def release_arrays(seed=0, metadata_2d=True, y_dtype=np.float64, n_objects=3, per_lighting=2, d=8):
    """Arrays shaped like a released file, rows in a shuffled (non-grouped) order."""
    rng = np.random.default_rng(seed)
    names = [f"00{o}_thing{s}" for o in range(n_objects) for s in SUFFIXES for _ in range(per_lighting)]
    order = rng.permutation(len(names))
    names = np.array(names)[order]
    meta = (np.array([[nm, str(rng.integers(0, 90)), str(rng.integers(0, 360))] for nm in names])
            if metadata_2d else names)
    return {"y_all": rng.random((len(names), 4)).astype(y_dtype),
            "all_embeddings": rng.standard_normal((len(names), d)).astype(np.float32), "all_metadata": meta}


def write_npz(path, arrays):
    np.savez(path, **arrays)
    return path


CATEGORIES = "Model Name,Category\n000_thing_flash2,Can\n001_thing_realistic,Tool\n002_thing,Box\n"


@pytest.fixture
def categories(tmp_path):
    path = tmp_path / "cats.csv"
    path.write_text(CATEGORIES)
    return path


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """A warehouse holding one good import (tests that use it must leave it unchanged), and its categories CSV."""
    root = tmp_path_factory.mktemp("imported")
    cats = root / "cats.csv"
    cats.write_text(CATEGORIES)
    wh = Warehouse(root / "data")
    import_npz(wh, write_npz(root / "good.npz", release_arrays()), "good", "dcd", cats)
    return wh, cats


def snapshot(wh):
    return {t: wh.rows(f"SELECT * EXCLUDE (created_at) FROM {t} ORDER BY ALL" if t not in ("models", "metrics")
                       else f"SELECT * FROM {t} ORDER BY ALL") for t in TABLES}


@pytest.mark.parametrize("metadata_2d,y_dtype", [(True, np.float64), (False, np.float32)])
def test_import_export_round_trip_is_exact(tmp_path, data_dir, categories, metadata_2d, y_dtype):
    arrays = release_arrays(metadata_2d=metadata_2d, y_dtype=y_dtype)
    src = write_npz(tmp_path / "ycb_dcd.npz", arrays)
    wh = Warehouse(data_dir)
    summary = import_npz(wh, src, "rel", "dcd", categories)
    assert summary["rows"] == 18 and summary["objects"] == 3 and summary["warnings"] == []
    assert summary["models"] == ["imported.hunyuan3d-2", "imported.instantmesh", "imported.trellis",
                                 "imported.triposr"]
    out = export_npz(wh, tmp_path / "out.npz", "rel", "dcd")
    with np.load(out, allow_pickle=False) as back:
        for key, want in arrays.items():
            got = back[key]
            assert got.dtype == want.dtype and got.shape == want.shape and np.array_equal(got, want), key
        assert back["model_names"].tolist() == list(MODEL_NAMES)
    cats = dict(wh.rows("SELECT name, category FROM objects WHERE dataset = 'rel'"))
    assert cats == {"000_thing": "Can", "001_thing": "Tool", "002_thing": "Box"}
    lightings = {r[0] for r in wh.rows("SELECT DISTINCT lighting FROM views")}
    assert lightings == {"flash", "surround", "real"}
    assert wh.rows("SELECT count(*) FROM scores_wide_dcd WHERE dataset = 'rel'") == [(18,)]


def test_training_matrix_equals_y_all(tmp_path, data_dir, categories):
    arrays = release_arrays(seed=3)
    summary = import_npz(Warehouse(data_dir), write_npz(tmp_path / "a.npz", arrays), "rel", "iou", categories)
    wh = Warehouse(data_dir)
    td = load_training_data(wh, "iou", "imported:rel", summary["extractor_version"], dataset="rel")
    rows = imported_rows(wh, "rel")
    order = np.array([rows[v][0] for v in td.view_ids])  # td rows come in view_id order
    assert sorted(order.tolist()) == list(range(18))
    assert np.array_equal(td.S, arrays["y_all"][order])
    assert np.array_equal(td.X, arrays["all_embeddings"][order])
    assert td.models == summary["models"] and td.kinds == ["viewpoint_dependent"] * 4
    assert td.higher_is_better  # iou; dcd/cd/emd import as lower-is-better
    names = [f"{o}_{lt}" for o, lt in zip(td.objects, td.lightings)]
    want = [n.replace("_flash2", "_flash").replace("_surround2", "_surround").replace("_realistic", "_real")
            for n in arrays["all_metadata"][order, 0]]
    assert names == want
    costs = dict(wh.rows("SELECT model, declared_costs::VARCHAR FROM models"))
    assert costs["imported.triposr"] == '{"gpu_memory_gb": 6.0, "latency_s": 0.5}'
    assert wh.rows("SELECT direction, worst_value FROM metrics WHERE metric = 'iou'") == [("higher", 0.0)]


def test_importing_twice_adds_nothing(tmp_path, data_dir):
    src = write_npz(tmp_path / "a.npz", release_arrays())
    wh = Warehouse(data_dir)
    first = import_npz(wh, src, "rel", "dcd")
    before = snapshot(wh)
    second = import_npz(wh, src, "rel", "dcd")
    assert first["added"]["scores"] == 72 and set(second["added"].values()) == {0}
    assert snapshot(wh) == before


@pytest.mark.parametrize("break_it,match", [
    (lambda a: a.pop("all_embeddings"), "all_embeddings"),
    (lambda a: a.update(y_all=a["y_all"][:, :3]), "y_all"),
    (lambda a: a.update(all_embeddings=a["all_embeddings"][:-1]), "all_embeddings"),
    (lambda a: a["y_all"].__setitem__((4, 2), np.nan), "NaN"),
    (lambda a: a["all_metadata"].__setitem__((0, 0), "999_stranger_flash2"), "999_stranger"),
])
def test_bad_files_import_nothing(tmp_path, imported, break_it, match):
    wh, categories = imported
    before = snapshot(wh)
    arrays = release_arrays(seed=1)
    arrays["all_metadata"] = arrays["all_metadata"].astype("<U40")
    break_it(arrays)
    with pytest.raises(NpzFormatError, match=match):
        import_npz(wh, write_npz(tmp_path / "bad.npz", arrays), "bad", "dcd", categories)
    assert snapshot(wh) == before


def test_unknown_metric_and_taken_names_are_refused(tmp_path, data_dir):
    wh = Warehouse(data_dir)
    src = write_npz(tmp_path / "a.npz", release_arrays())
    with pytest.raises(InvalidInputError, match="eval3d_struct_gt") as err:
        import_npz(wh, src, "rel", "chamfer")
    assert all(m in str(err.value) for m in IMPORT_METRICS) and len(IMPORT_METRICS) == 7
    import_npz(wh, src, "rel", "dcd")
    before = snapshot(wh)
    other = write_npz(tmp_path / "b.npz", release_arrays(seed=9))
    with pytest.raises(InvalidInputError, match="already holds .*a.npz"):
        import_npz(wh, other, "rel", "dcd")
    with pytest.raises(InvalidInputError, match="already holds"):
        import_npz(wh, src, "rel", "emd")  # same file, other metric: a different dataset
    wh.insert("datasets", [{"dataset": "mine", "source": "builtin"}])
    with pytest.raises(InvalidInputError, match="already holds builtin data"):
        import_npz(wh, src, "mine", "dcd")
    with pytest.raises(InvalidInputError, match="not a safe path component"):
        import_npz(wh, src, "../x", "dcd")
    assert {t: v for t, v in snapshot(wh).items() if t != "datasets"} == \
        {t: v for t, v in before.items() if t != "datasets"}


def add_pipeline_dataset(wh, metric="dcd"):
    """A small dataset as the pipeline writes it: two viewpoint-dependent models and a scanner, 2 objects × 3 views."""
    spec = get_metric(metric)
    wh.insert("datasets", [{"dataset": "pipe", "source": "builtin"}])
    wh.insert("metrics", [{"metric": metric, "metric_version": spec.version, "direction": spec.direction,
                           "worst_value": spec.worst_value}])
    wh.insert("models", [{"model": m, "model_version": "1", "kind": k} for m, k in
                         (("trellis", "viewpoint_dependent"), ("lathe", "viewpoint_dependent"),
                          ("scanner", "view_invariant"))])
    rows = {t: [] for t in ("objects", "views", "reconstructions", "scores", "features")}
    for o, obj in enumerate(("mug", "bowl")):
        oid = object_id("pipe", obj)
        rows["objects"].append({"object_id": oid, "dataset": "pipe", "name": obj, "category": "Kitchen",
                                "mesh_uri": f"file:///m/{obj}.obj", "valid": True})
        rec = recon_id(oid, "scanner", "1")
        rows["reconstructions"].append({"recon_id": rec, "object_id": oid, "model": "scanner", "model_version": "1",
                                        "status": "ok"})
        rows["scores"].append({"recon_id": rec, "metric": metric, "metric_version": spec.version, "value": 0.01,
                               "failed": False})
        for e, (elev, light) in enumerate(((45.0, "flash"), (60.0, "flash"), (45.0, "surround"))):
            vid = view_id(oid, "gso15", elev, 30.0, light, "r1")
            rows["views"].append({"view_id": vid, "object_id": oid, "protocol": "gso15", "elevation": elev,
                                  "azimuth": 30.0, "lighting": light, "renderer": "r1", "image_uri": "file:///x.png"})
            rows["features"].append({"view_id": vid, "extractor": "handcrafted", "extractor_version": "h1", "dim": 2,
                                     "vector": [float(o), float(e)]})
            for j, model in enumerate(("trellis", "lathe")):
                rec = recon_id(vid, model, "1")
                rows["reconstructions"].append({"recon_id": rec, "view_id": vid, "object_id": oid, "model": model,
                                                "model_version": "1", "status": "ok"})
                rows["scores"].append({"recon_id": rec, "metric": metric, "metric_version": spec.version,
                                       "value": 0.1 * o + 0.01 * e + 0.001 * j, "failed": False})
    wh.insert_many(rows)


def test_import_and_pipeline_scores_of_one_metric_both_stay_visible(tmp_path, data_dir):
    wh = Warehouse(data_dir)
    add_pipeline_dataset(wh)
    count = "SELECT count(*) FROM score_long WHERE dataset = ?"
    before = wh.rows(count, ["pipe"])
    summary = import_npz(wh, write_npz(tmp_path / "a.npz", release_arrays()), "rel", "dcd")
    assert wh.rows(count, ["pipe"]) == before == [(18,)]  # 6 views × (2 dependent + 1 scanner)
    assert wh.rows("SELECT metric_version FROM current_metrics WHERE metric = 'dcd'") == [(get_metric("dcd").version,)]
    assert summary["warnings"] == []
    assert wh.rows(count, ["rel"])[0][0] == summary["rows"] * 4  # every imported score is in score_long
    assert export_npz(wh, tmp_path / "out.npz", "rel", "dcd").is_file()


def test_export_of_pipeline_data_and_reimport(tmp_path, data_dir):
    wh = Warehouse(data_dir)
    add_pipeline_dataset(wh)
    out = export_npz(Warehouse(data_dir, read_only=True), tmp_path / "pipe.npz", "pipe", "dcd")
    with np.load(out, allow_pickle=False) as f:
        y, meta, names = f["y_all"], f["all_metadata"], f["model_names"].tolist()
        assert f["all_embeddings"].dtype == np.float32 and f["all_embeddings"].shape == (6, 2)
    assert names == ["lathe", "trellis"]  # viewpoint-dependent only, load_training_data's order
    assert meta[:, 0].tolist() == ["bowl_flash2", "bowl_flash2", "bowl_surround2",
                                   "mug_flash2", "mug_flash2", "mug_surround2"]
    assert meta[:, 2:].tolist()[:2] == [["Kitchen", "gso15", "45", "30"], ["Kitchen", "gso15", "60", "30"]]
    assert np.allclose(y[:, 1] - y[:, 0], -0.001) and np.allclose(y[0], [0.101, 0.1])
    cats = export_categories(Warehouse(data_dir, read_only=True), tmp_path / "pipe.csv", "pipe")
    assert cats.read_text().splitlines() == ["Model Name,Category", "bowl,Kitchen", "mug,Kitchen"]
    fresh = Warehouse(tmp_path / "fresh")
    summary = import_npz(fresh, out, "again", "dcd", cats)
    assert summary["models"] == ["imported.lathe", "imported.trellis"]
    assert fresh.rows("SELECT DISTINCT category FROM objects WHERE dataset = 'again'") == [("Kitchen",)]
    # lathe is a model of scout's pool: its declared costs come along, so the deferral families can be built
    costs = dict(fresh.rows("SELECT model, declared_costs FROM models WHERE model LIKE 'imported.%'"))
    assert json.loads(costs["imported.lathe"]) == dict(get_model("lathe").spec.declared_costs)
    assert costs["imported.trellis"] is None
    back = export_npz(fresh, tmp_path / "again.npz", "again", "dcd")
    with np.load(back) as a, np.load(out) as b:
        assert all(np.array_equal(a[k], b[k]) and a[k].dtype == b[k].dtype for k in b.files)


def test_an_object_listed_twice_keeps_its_last_category_with_a_warning(tmp_path, data_dir):
    """The release's GSO file lists one object twice; the release's dict(zip(...)) keeps the last row."""
    cats = tmp_path / "model_categories_real_gso.csv"
    cats.write_text("Model Name,Category\n000_thing,Toy\n001_thing,Tool\n002_thing,Box\n000_thing,Kitchenware\n")
    wh = Warehouse(data_dir)
    summary = import_npz(wh, write_npz(tmp_path / "a.npz", release_arrays()), "rel", "dcd", cats)
    (warning,) = summary["warnings"]
    assert "'000_thing' is listed 2 times (rows 0 and 3" in warning and "'Toy' and 'Kitchenware'" in warning
    assert "keeping the last, 'Kitchenware'" in warning
    assert dict(wh.rows("SELECT name, category FROM objects WHERE dataset = 'rel'"))["000_thing"] == "Kitchenware"


def test_imported_datasets_default_to_their_own_extractor_and_errors_name_the_extractors(tmp_path, data_dir):
    wh = Warehouse(data_dir)
    summary = import_npz(wh, write_npz(tmp_path / "a.npz", release_arrays()), "rel", "dcd")
    assert resolve_extractor(wh, None, "rel") == ("imported:rel", summary["extractor_version"])
    assert resolve_extractor(wh, "imported:rel", None) == ("imported:rel", summary["extractor_version"])
    name, version = resolve_extractor(wh, "handcrafted", "rel")  # the registered extractor, which rel lacks
    with pytest.raises(InvalidInputError, match=r"no view has both handcrafted features .* has features of "
                                                r"imported:rel \(version [0-9a-f]{16}, 18 views of rel\)"):
        load_training_data(wh, "dcd", name, version, dataset="rel")
    assert available_extractors(wh, "rel") == [{"dataset": "rel", "extractor": "imported:rel",
                                                "extractor_version": summary["extractor_version"], "views": 18}]
    # train's and evaluate's default (`--extractor` left out): the imported features, for rel and for all datasets
    assert default_extractor(wh, "rel") == default_extractor(wh, None) == "imported:rel"
    add_pipeline_dataset(wh)
    assert resolve_extractor(wh, None, "pipe") == ("handcrafted", "h1")
    assert default_extractor(wh, "pipe") == default_extractor(wh, None) == "handcrafted"
    assert default_extractor(wh, "rel") == "imported:rel"
    with pytest.raises(InvalidInputError, match="share no feature extractor"):
        resolve_extractor(wh, None, ["rel", "pipe"])
    both = load_training_data(wh, "dcd", "handcrafted", "h1", dataset=["pipe"])
    assert both.datasets.tolist() == ["pipe"] * 6


def test_an_imported_release_file_runs_the_appendix_analyses(tmp_path, data_dir):
    """Import → the dataset's own extractor → RoutingData → per-seed analyses → summaries, as a flow will."""
    from scout.routing.evaluation.experiments import policy, proxy_ablation, sweeps
    from scout.routing.registry import RouterSettings

    wh = Warehouse(data_dir)
    import_npz(wh, write_npz(tmp_path / "a.npz", release_arrays(n_objects=12, per_lighting=2, d=6)), "rel", "dcd")
    name, version = resolve_extractor(wh, None, "rel")
    data = load_training_data(wh, "dcd", name, version, dataset="rel").routing_data("dcd")
    fast = RouterSettings(metric="dcd", profile="paper-ycb-dcd",
                          overrides={"scout.epochs": 1, "scout.cv_folds": 2, "scout.batch_size": 16})
    rows = [r for seed in (0, 1) for r in proxy_ablation.proxy_ablation_seed(data, seed, fast)]
    assert {r["z_mode"] for r in rows} == {"weighted", "true", "equal", "onehot"} and len(rows) == 8
    assert all(t["n_seeds"] == 2 for t in proxy_ablation.proxy_ablation_tests(rows))
    sweep = sweeps.sweep_seed(data, 0, fast, sweeps.sweep_spec("knn", "k", (1, 3)))
    assert [r["value"] for r in sweep] == [1, 3]
    shares = policy.policy_summary(policy.policy_seed(data, 0, fast, ("knn",), subspaces=("c0",)))
    assert {s["group"] for s in shares if s["grouping"] == "elevation_band"} == {"unknown"}  # no angles imported
