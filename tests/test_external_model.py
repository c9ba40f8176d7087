"""A real external program in the pool, end to end through the CLI as a new user runs it: `scout models add
--recipe deploy/models/examples/depth-poisson.toml`, then reconstruct → score → features → train → route with it,
its rows in every table; the router's inputs are enforced and features computed by `route` equal the stored ones."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "deploy" / "models" / "examples" / "depth-poisson.toml"
MODELS = "depth-poisson,support-extrude"


def scout(data_dir: Path, *args: str, timeout: int = 900, services: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m cli`; with ``services`` (warm_services) its flows run on that Prefect API and Dask cluster."""
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "SCOUT_DASK_ADDRESS")}
    env.update(PYTHONPATH=str(REPO), COLUMNS="200", **(services or {}))
    return subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def ok(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.fixture(scope="module")
def built(tmp_path_factory, warm_services) -> tuple[Path, dict[str, str]]:
    """A warehouse built with the example in the pool (its flows on one warm API and cluster); what each command
    printed."""
    data_dir = tmp_path_factory.mktemp("external-model") / "data"
    printed = {}

    def run(*args: str) -> str:
        return ok(scout(data_dir, *args, services=warm_services))

    run("datasets", "add", "builtin", "--objects", "3")
    run("generate", "--protocol", "custom:45@30", "--lighting", "flash", "--size", "48")
    printed["add"] = run("models", "add", "--recipe", str(RECIPE.relative_to(REPO)))
    printed["list"] = run("models", "list", "--format", "json")
    printed["reconstruct"] = run("reconstruct", "--models", MODELS)
    printed["score"] = run("score", "--metrics", "cd_l2")
    printed["train"] = run("train", "--metric", "cd_l2", "--router", "lr")
    printed["train_rgb"] = run("train", "--metric", "cd_l2", "--router", "lr", "--inputs", "rgb")
    return data_dir, printed


def test_the_recipe_model_is_in_the_pool_of_every_later_command(built):
    data_dir, printed = built
    assert "model depth-poisson version 1+" in printed["add"] and "registered from" in printed["add"]
    listed = {row["model"]: row for row in json.loads(printed["list"])}
    assert listed["depth-poisson"]["source"].startswith(f"recipe {RECIPE}")
    again = ok(scout(data_dir, "models", "add", "--recipe", str(RECIPE)))
    assert "is already registered (3 reconstructions stored)" in again  # one per view
    assert "reconstruct: up to date" in ok(scout(data_dir, "reconstruct", "--models", "depth-poisson"))


def test_its_rows_are_in_every_table(built):
    data_dir, _ = built
    wh = Warehouse(data_dir, read_only=True)
    (recipe,) = wh.rows("SELECT recipe FROM models WHERE model = 'depth-poisson'")[0]
    record = json.loads(recipe)
    assert record["path"] == str(RECIPE) and len(record["sha256"]) == 64 and record["added"]
    recons = wh.rows("SELECT status, error, peak_mem_mb, peak_gpu_mem_mb, mesh_uri FROM reconstructions"
                     " WHERE model = 'depth-poisson'")
    assert len(recons) == 3 and all(r[0] == "ok" for r in recons), recons
    # the program is a grandchild of the worker: its interpreter with numpy and open3d alone is over 60 MB
    assert all(r[2] > 60 for r in recons) and all(r[3] is None for r in recons)  # no GPU here: NULL, not 0
    assert all(Path(r[4].removeprefix("file://")).is_file() for r in recons)
    scores = wh.rows("SELECT count(*), count(*) FILTER (WHERE NOT failed) FROM scores s JOIN reconstructions r"
                     " USING (recon_id) WHERE r.model = 'depth-poisson' AND s.metric = 'cd_l2'")[0]
    assert scores == (3, 3)
    assert wh.rows("SELECT count(*) FROM score_long WHERE model = 'depth-poisson'")[0][0] == 3
    features = wh.rows("SELECT DISTINCT inputs FROM features WHERE extractor = 'handcrafted'")
    assert features == [(["rgb", "mask", "depth", "elevation"],)]
    runs = wh.rows("SELECT extractor, models FROM router_runs ORDER BY extractor")
    assert [r[0] for r in runs] == ["handcrafted", "handcrafted[rgb]"]
    assert all("depth-poisson" in {m["model"] for m in json.loads(r[1])} for r in runs)
    costs = dict(wh.rows("SELECT model, latency_from FROM model_costs"))
    assert costs["depth-poisson"] == "measured"


def _artifact(data_dir: Path, extractor: str) -> Path:
    uri = Warehouse(data_dir, read_only=True).rows("SELECT artifact_uri FROM router_runs WHERE extractor = ?",
                                                   [extractor])[0][0]
    return Path(uri.removeprefix("file://"))


def _stored_view(data_dir: Path) -> dict:
    wh = Warehouse(data_dir, read_only=True)
    return wh.query("SELECT v.view_id, v.image_uri, v.mask_uri, v.depth_uri, v.elevation, f.vector FROM views v"
                    " JOIN features f USING (view_id) WHERE f.extractor = 'handcrafted' ORDER BY v.view_id LIMIT 1"
                    ).to_pylist()[0]


def test_route_needs_the_inputs_the_router_was_trained_with(built):
    data_dir, _ = built
    view = _stored_view(data_dir)
    files = {key: view[f"{key}_uri"].removeprefix("file://") for key in ("image", "mask", "depth")}
    router = str(_artifact(data_dir, "handcrafted"))
    refused = scout(data_dir, "route", files["image"], "--router", router, "--mask", files["mask"])
    assert refused.returncode == 2 and "gives no depth, elevation" in refused.stderr, refused.stderr
    assert "--depth FILE" in refused.stderr and "scout train --inputs rgb" in refused.stderr
    decision = json.loads(ok(scout(data_dir, "route", files["image"], "--router", router, "--mask", files["mask"],
                                   "--depth", files["depth"], "--elevation", str(view["elevation"]), "--json")))
    assert decision["model"] in MODELS.split(",")
    rgb_only = json.loads(ok(scout(data_dir, "route", files["image"], "--router",
                                   str(_artifact(data_dir, "handcrafted[rgb]")), "--json")))
    assert rgb_only["model"] in MODELS.split(",")


def test_features_route_computes_from_a_stored_views_files_equal_the_stored_ones(built):
    import scout.routing
    from scout.features.inputs import load_depth, load_mask

    data_dir, _ = built
    view = _stored_view(data_dir)
    runtime = scout.routing.load(_artifact(data_dir, "handcrafted"))
    assert runtime.inputs == ["rgb", "mask", "depth", "elevation"]
    path = {key: view[f"{key}_uri"].removeprefix("file://") for key in ("image", "mask", "depth")}
    computed = runtime.features(path["image"], mask=load_mask(path["mask"]), depth=load_depth(path["depth"]),
                                camera_elevation=view["elevation"])[0]
    assert np.array_equal(computed, np.asarray(view["vector"], np.float32))
    rgb_only = scout.routing.load(_artifact(data_dir, "handcrafted[rgb]"))
    assert rgb_only.inputs == ["rgb"]
    assert not np.array_equal(rgb_only.features(path["image"])[0], computed)  # estimated mask, no depth
