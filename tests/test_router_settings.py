"""Router settings: declared per router, overrides checked with clear errors, paper profiles, recorded in artifacts."""

from __future__ import annotations

import json
import pickle

import pytest

from scout.errors import InvalidInputError
from scout.routing.defaults import PROFILES, metric_defaults
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.registry import ROUTERS, RouterSettings, check_overrides, make_router, router_settings
from scout.routing.runtime.artifact import ArtifactMeta, load_router, save_router
from scout.routing.settings import SettingValueError, UnknownSettingError, parse_assignments


@pytest.mark.parametrize("name", sorted(ROUTERS))
def test_every_router_declares_typed_settings_whose_defaults_pass_their_own_checks(name):
    settings = router_settings(name)
    assert len({s.name for s in settings}) == len(settings)
    router = make_router(name)
    assert set(router.params) == {s.name for s in settings}
    for s in settings:
        assert s.describe().startswith(s.name)
        assert router.params[s.name] == s.default


def test_overrides_are_parsed_from_strings_and_checked():
    checked = check_overrides({"scout.beta": "0.5", "scout.T": 0.5, "knn.k": "20", "scout.smoothing": "false",
                               "scout.z_clip": "1e-6,1e6", "scout.init_seed": "none", "scout.view_invariant": "ridge",
                               "scout-nodc.epochs": "1e1"})
    assert checked == {"scout": {"beta": 0.5, "T": 0.5, "smoothing": False, "z_clip": [1e-6, 1e6],
                                 "init_seed": None, "view_invariant": "ridge"},
                       "knn": {"k": 20}, "scout-nodc": {"epochs": 10}}
    assert parse_assignments(["scout.beta=0.5", " knn.k = 3"]) == {"scout.beta": "0.5", "knn.k": "3"}


@pytest.mark.parametrize("overrides,error,match", [
    ({"scout.bta": 1}, UnknownSettingError, r"unknown setting 'scout.bta': router 'scout' has T \(float.*beta"),
    ({"scot.beta": 1}, UnknownSettingError, r"router 'scot'.*routers: \["),
    ({"beta": 1}, UnknownSettingError, "<router>.<setting>"),
    ({"scout.beta": 1.5}, SettingValueError, r"scout.beta = 1.5: out of range; expected beta \(float; \[0, 1\]"),
    ({"scout.T": 0}, SettingValueError, r"scout.T = 0: out of range.*\(0, inf\)"),
    ({"knn.k": "2.5"}, SettingValueError, "not a whole number"),
    ({"knn.k": True}, SettingValueError, "boolean"),
    ({"scout.z_mode": "best"}, SettingValueError, "weighted|true|equal|onehot"),
    ({"scout.smoothing": "maybe"}, SettingValueError, "true/false"),
    ({"scout.z_clip": "5,1"}, SettingValueError, "low < high"),
    ({"scout.view_invariant": "laser"}, SettingValueError, "unknown view-invariant scorer"),
    ({"zooter.view_invariant": "mean"}, UnknownSettingError, "router 'zooter' has"),  # coupled: no scorer
])
def test_bad_overrides_name_the_key_and_what_is_allowed(overrides, error, match):
    with pytest.raises(error, match=match):
        RouterSettings(overrides=overrides)
    with pytest.raises(InvalidInputError):
        check_overrides(overrides)
    with pytest.raises(InvalidInputError, match="--set"):
        parse_assignments(["scout.beta"])


def test_paper_profiles_give_the_appendix_table():
    assert metric_defaults("scout", "dcd", "paper-gso") == {"T": 1.0, "beta": 0.7}
    assert metric_defaults("scout-nodc", "dcd", "paper-ycb-dcd") == {"T": 0.5, "beta": 0.5}
    table = {"cd_l2": 0.1, "cd_l1": 0.2, "iou": 2.0, "emd": 0.15, "eval3d_geo_gt": 0.1, "eval3d_struct_gt": 0.2}
    for metric, T in table.items():
        assert metric_defaults("scout", None, f"paper-ycb-{metric}") == {"T": T, "beta": 0.5}
        assert metric_defaults("zooter", metric, "paper-ycb") == {"T": T, "beta": 0.5}
        assert metric_defaults("scout", metric) == {"T": T, "beta": 0.5}  # no profile: the metric's own
    assert metric_defaults("knn", "dcd", "paper-gso") == {}
    assert {"paper-gso", "paper-ycb-dcd", "paper-ycb-iou", "gso", "ycb"} <= set(PROFILES)
    with pytest.raises(InvalidInputError, match="tuned for metric 'iou'.*paper-ycb-dcd"):
        RouterSettings(metric="dcd", profile="paper-ycb-iou")
    with pytest.raises(InvalidInputError, match="dcd only"):
        metric_defaults("scout", "iou", "paper-gso")
    with pytest.raises(InvalidInputError, match="unknown profile 'bigbird'"):
        RouterSettings(profile="bigbird")


def test_settings_factory_applies_profile_then_overrides_and_records_them():
    settings = RouterSettings(metric="dcd", profile="paper-ycb-dcd", overrides={"scout.beta": "0.3", "knn.k": 7})
    scout = settings("scout")
    assert (scout.params["T"], scout.params["beta"]) == (0.5, 0.3)
    assert settings("knn").params["k"] == 7 and settings("scout-nodc").params["beta"] == 0.5
    assert settings("scout", epochs=3).params["epochs"] == 3  # a per-call extra (a sweep's value) wins
    record = settings.record(["scout", "knn"])
    assert record["profile"] == "paper-ycb-dcd" and record["overrides"] == {"scout.beta": "0.3", "knn.k": 7}
    assert record["routers"]["scout"]["beta"] == 0.3 and record["routers"]["knn"]["k"] == 7
    assert pickle.loads(pickle.dumps(settings))("scout").params == scout.params
    assert scout.settings_record()["overrides"] == {"beta": 0.3}


def test_artifact_stores_the_settings_used(tmp_path):
    data = synthetic_scores(n_objects=10, views=3, d=8, seed=0)
    router = RouterSettings(metric="dcd", profile="paper-gso", overrides={"scout.epochs": 1, "scout.cv_folds": 2})(
        "scout").fit(data.X, data.S, data.objects, data.categories, data.kinds, False, seed=0, names=data.names)
    path = save_router(router, tmp_path / "r", ArtifactMeta(feature_extractor="synthetic",
                                                             feature_extractor_version="0"))
    loaded = load_router(path)
    assert loaded.settings == router.settings_record()
    assert loaded.settings["profile"] == "paper-gso" and loaded.settings["overrides"] == {"epochs": 1, "cv_folds": 2}
    assert loaded.settings["values"]["T"] == 1.0
    document = json.loads((path / "router.json").read_text())
    assert document["router"]["settings"]["values"]["epochs"] == 1
