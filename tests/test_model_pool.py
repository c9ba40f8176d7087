"""The model pool outlives a command: `scout models add --recipe` registers an external model in the warehouse
(path + content hash), so every later command and process plans it; an edited recipe added again is a new
version whose cells alone become missing, and one that moved or changed under its version is a clear error
naming the file; $SCOUT_MODEL_RECIPES adds recipes without a warehouse; `scout models remove` takes a model out
of the pool and keeps its rows. (Running such a model on workers: test_external_model.py, test_placement.py.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from scout.reconstruct import registry
from scout.reconstruct.external import RecipeChangedError, RecipeError
from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]
PROBE = 'name = "probe"\nversion = "1"\ncommand = ["{python}", "-c", "pass", "{out}"]\ntimeout_s = %d\n'


def scout(data_dir: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "SCOUT_MODEL_RECIPES")}
    environ.update(PYTHONPATH=str(REPO), COLUMNS="200", **(env or {}))
    return subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *args], cwd=REPO, env=environ,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture
def fresh_registry(monkeypatch):
    """Each test loads the registry anew (the recipes of one warehouse do not leak into the next test)."""
    monkeypatch.delenv("SCOUT_MODEL_RECIPES", raising=False)
    monkeypatch.setattr(registry, "_registry", None)


@pytest.fixture
def wh(data_dir, fresh_registry) -> Warehouse:
    """Two valid objects with two views each (rows only: planning reads no files)."""
    warehouse = Warehouse(data_dir)
    warehouse.insert("datasets", [{"dataset": "d", "source": "folder", "root_uri": None, "params": {}}])
    warehouse.insert("objects", [{"object_id": f"o{i}", "dataset": "d", "name": f"n{i}", "mesh_uri": f"file:///m{i}",
                                  "valid": True} for i in range(2)])
    warehouse.insert("views", [{"view_id": f"v{i}{j}", "object_id": f"o{i}", "protocol": "custom", "lighting": "flash",
                                "image_uri": f"file:///v{i}{j}.png", "renderer": "r", "K": [1.0] * 9,
                                "cam_to_world": [1.0] * 16} for i in range(2) for j in range(2)])
    return warehouse


def plan(wh: Warehouse, names: list[str] | None = None) -> list[dict]:
    from flows.pool import select_models
    from flows.reconstruct import plan_reconstruct

    registry.reload_registry()  # as a later command or process would start
    return plan_reconstruct(wh, select_models(names, wh))


def store(wh: Warehouse, cells: list[dict]) -> None:
    wh.insert("reconstructions", [{"recon_id": c["recon_id"], "view_id": c["view"]["view_id"],
                                   "object_id": c["object_id"], "model": c["model"],
                                   "model_version": c["model_version"], "status": "ok"} for c in cells])


def test_an_added_recipe_is_planned_by_every_later_command_and_a_new_version_recomputes_only_it(wh, tmp_path):
    recipe = tmp_path / "probe.toml"
    recipe.write_text(PROBE % 60)
    added = scout(wh.data_dir, "models", "add", "--recipe", str(recipe))
    assert added.returncode == 0 and "model probe version 1+" in added.stdout, added.stderr
    listed = json.loads(scout(wh.data_dir, "models", "list", "--format", "json").stdout)  # another process
    assert {r["model"]: r["source"] for r in listed}["probe"].startswith(f"recipe {recipe}")
    cells = plan(wh, ["probe"])
    assert len(cells) == 4 and cells[0]["source"] == {"recipe": str(recipe), "sha256": cells[0]["source"]["sha256"]}
    first_version = cells[0]["model_version"]
    store(wh, cells)
    assert plan(wh, ["probe"]) == []
    recipe.write_text("# a comment changes nothing\n" + PROBE % 60)
    assert plan(wh, ["probe"]) == []  # the content hash is of the parsed recipe
    recipe.write_text(PROBE % 90)  # new content under the same declared version
    with pytest.raises(RecipeChangedError, match=f"model recipe {recipe} changed since it was registered"):
        plan(wh)
    again = scout(wh.data_dir, "models", "add", "--recipe", str(recipe))
    assert again.returncode == 0 and "earlier versions" in again.stdout, again.stderr
    new = plan(wh, ["probe"])
    assert len(new) == 4 and new[0]["model_version"] != first_version  # exactly its cells are missing again
    assert wh.rows("SELECT count(*) FROM reconstructions WHERE model_version = ?", [first_version])[0][0] == 4


def test_a_moved_recipe_is_an_error_naming_the_file(wh, tmp_path):
    recipe = tmp_path / "probe.toml"
    recipe.write_text(PROBE % 60)
    assert scout(wh.data_dir, "models", "add", "--recipe", str(recipe)).returncode == 0
    recipe.rename(tmp_path / "moved.toml")
    with pytest.raises(RecipeError, match=f"model recipe {recipe} does not exist .*moved"):
        plan(wh)
    listing = scout(wh.data_dir, "models", "list")
    assert listing.returncode == 2 and str(recipe) in listing.stderr
    assert scout(wh.data_dir, "models", "add", "--recipe", str(tmp_path / "moved.toml")).returncode == 0
    assert len(plan(wh, ["probe"])) == 4  # same content, same version: registered where it is now


def test_recipes_from_the_environment_need_no_warehouse(wh, tmp_path, monkeypatch):
    folder = tmp_path / "fleet"
    folder.mkdir()
    (folder / "probe.toml").write_text(PROBE % 60)
    listed = json.loads(scout(wh.data_dir, "models", "list", "--format", "json",
                              env={"SCOUT_MODEL_RECIPES": str(folder)}).stdout)
    assert "probe" in {r["model"] for r in listed}
    assert "probe" not in {r["model"] for r in json.loads(scout(wh.data_dir, "models", "list", "--format",
                                                                "json").stdout)}
    monkeypatch.setenv("SCOUT_MODEL_RECIPES", str(folder))
    assert len(plan(wh, ["probe"])) == 4
    monkeypatch.setenv("SCOUT_MODEL_RECIPES", str(tmp_path / "nowhere"))
    with pytest.raises(RecipeError, match="nowhere"):
        plan(wh)


def test_a_removed_model_leaves_the_pool_and_keeps_its_rows(wh):
    lathe = plan(wh, ["lathe"])
    store(wh, lathe)
    from flows.pool import model_rows, select_models

    wh.insert("models", model_rows(select_models(["lathe"], wh)))
    removed = scout(wh.data_dir, "models", "remove", "lathe")
    assert removed.returncode == 0 and "its 4 stored reconstructions stay" in removed.stdout, removed.stderr
    assert "lathe" not in {s.name for s in select_models(None, wh)}
    assert "lathe" not in {r["model"] for r in json.loads(scout(wh.data_dir, "models", "list", "--format",
                                                                "json").stdout)}
    with pytest.raises(ValueError, match=r"taken out of the pool .*scout models add NAME"):
        select_models(["lathe"], wh)
    assert wh.rows("SELECT count(*) FROM reconstructions WHERE model = 'lathe'")[0][0] == 4  # still queryable
    assert wh.rows("SELECT count(*) FROM current_models WHERE model = 'lathe'")[0][0] == 0
    back = scout(wh.data_dir, "models", "add", "lathe")
    assert back.returncode == 0 and "back in the pool" in back.stdout
    assert plan(wh, ["lathe"]) == []  # its rows count again: nothing to recompute
    unknown = scout(wh.data_dir, "models", "remove", "no-such-model")
    assert unknown.returncode == 2 and "unknown model 'no-such-model'" in unknown.stderr
