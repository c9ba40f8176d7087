"""Model names that check_model_name accepts ('Ext+Box', uppercase, '@') become wide-view columns after their rows
are stored (issue 17); names no wide view could hold (equal but for case, a key column's) are refused at insert."""

from __future__ import annotations

import pytest

from scout.errors import InvalidInputError
from scout.ids import check_model_name
from warehouse import Warehouse
from warehouse.views import refresh_wide_views

NAMES = ["Ext+Box", "lathe", "scanner-tsdf@16", 'q"uote']


def test_wide_views_hold_any_stored_model_name(data_dir):
    wh = Warehouse(data_dir)
    for name in NAMES[:3]:
        check_model_name(name)  # accepted names; the last one is not, but a row may still carry it
    wh.insert("datasets", [{"dataset": "d", "source": "builtin"}])
    wh.insert("objects", [{"object_id": "o1", "dataset": "d", "name": "can", "valid": True}])
    wh.insert("views", [{"view_id": "v0", "object_id": "o1", "protocol": "p", "lighting": "flash", "renderer": "r"}])
    wh.insert("models", [{"model": m, "model_version": "1", "kind": "viewpoint_dependent"} for m in NAMES])
    wh.insert("reconstructions", [{"recon_id": f"r{i}", "view_id": "v0", "object_id": "o1", "model": m,
                                   "model_version": "1", "status": "ok"} for i, m in enumerate(NAMES)])
    wh.insert("metrics", [{"metric": "it's", "metric_version": "1", "direction": "lower", "worst_value": 1.0}])
    wh.insert("scores", [{"recon_id": f"r{i}", "metric": "it's", "metric_version": "1", "value": i / 10,
                          "failed": False} for i in range(len(NAMES))])
    refresh_wide_views(wh, ["it's"])
    row = wh.query("SELECT * FROM scores_wide_it_s").to_pylist()
    assert len(row) == 1 and {m: row[0][m] for m in NAMES} == {m: i / 10 for i, m in enumerate(NAMES)}
    assert wh.rows('SELECT "Ext+Box" FROM scores_wide_it_s') == [(0.0,)]


def test_names_no_wide_view_could_hold_are_refused_before_anything_is_stored(data_dir):
    wh = Warehouse(data_dir)
    wh.insert("models", [{"model": "Ext+Box", "model_version": "1", "kind": "viewpoint_dependent"}])
    for bad, why in (("ext+box", "differ only in case"), ("Category", "key column")):
        with pytest.raises(InvalidInputError, match=why):
            wh.insert("models", [{"model": "fine", "model_version": "1", "kind": "viewpoint_dependent"},
                                 {"model": bad, "model_version": "1", "kind": "viewpoint_dependent"}])
    with pytest.raises(InvalidInputError, match="differ only in case"):
        wh.insert("models", [{"model": m, "model_version": "1", "kind": "view_invariant"} for m in ("A", "a")])
    assert wh.rows("SELECT model FROM models") == [("Ext+Box",)]
    assert wh.insert("models", [{"model": "Ext+Box", "model_version": "2", "kind": "viewpoint_dependent"}]) == 1
