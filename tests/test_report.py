"""The HTML report: built from a small warehouse of real rows (rendered views, PLY meshes, made-up but
consistent scores and evaluations), opened in headless Chromium, its tables checked against SQL.
"""

from __future__ import annotations

import json
import os
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from report import build_report
from scout.catalog.mesh_io import path_to_uri
from scout.errors import MissingResourceError
from scout.ids import object_id, recon_id, view_id
from scout.render.backend import ObjectRenderer
from scout.render.camera import ViewSpec, bounding_sphere
from warehouse import Warehouse

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SIZE = 64
ELEVATIONS = (35.0, 60.0, 85.0)
DEPENDENT = ("lathe", "support-extrude")
SCANNER = "scanner-tsdf@8"
ROUTERS = ("scout", "knn", "mean", "oracle")
SEEDS = (0, 1, 2)
BAD_REASON = "<b>no faces</b> & co"
LATEST, OLDER = "eval_latest", "eval_older"


def _shapes() -> dict[str, tuple[str, trimesh.Trimesh]]:
    shapes = {"can-1": ("Can", trimesh.creation.cylinder(0.04, 0.12, sections=24)),
              "bottle-1": ("Bottle", trimesh.creation.capsule(0.16, 0.03, count=[12, 12])),
              "box-1": ("Box", trimesh.creation.box([0.10, 0.06, 0.05]))}
    for _, mesh in shapes.values():
        mesh.apply_translation([0, 0, -mesh.bounds[0, 2]])
    return shapes


def _evaluation_rows(run_id: str, scale: float, views: list[tuple[str, str, float]], rng: np.random.Generator):
    """evaluations, curves and choices of one run; the 'mean' router's regret is each row's baseline."""
    evaluations, curves, choices = [], [], []
    base = {"c0": 0.10, "c": 0.20, "c_dep": 0.15}
    factor = {"scout": 0.5, "knn": 0.8, "mean": 1.0, "oracle": 0.0}
    for seed in SEEDS:
        baseline = {sub: scale * b * (1 + 0.1 * seed) for sub, b in base.items()}
        per_model = {sub: {"lathe": 1.5 * b, "support-extrude": 1.2 * b} for sub, b in baseline.items()}
        for sub in ("c0", "c"):  # the scanner is outside C ∩ {c_inv = ∞}
            per_model[sub][SCANNER] = 2.0 * baseline[sub]
        zero = {"latency": 0.40 + 0.01 * seed, "memory": 0.45 + 0.01 * seed}
        for router in ROUTERS:
            for sub, b in baseline.items():
                evaluations.append({"run_id": run_id, "dataset": "toy", "metric": "dcd", "router": router, "seed": seed,
                                    "subspace": sub,
                                    "regret": b * factor[router] + (0.003 * seed if router != "mean" else 0),
                                    "extras": {"baseline_regret": b, "grid_size": 10, "per_model": per_model[sub]}})
            for family, top in (("latency", 300.0), ("memory", 24.0)):
                evaluations.append({"run_id": run_id, "dataset": "toy", "metric": "dcd", "router": router, "seed": seed,
                                    "subspace": family, "regret": None,
                                    "aiq": 0.95 - 0.5 * factor[router] + 0.01 * seed + rng.uniform(0, 0.01),
                                    "extras": {"zero_router_aiq": zero[family]}})
                lam = np.linspace(0, 1, 40)
                cost = top * (1 - lam) ** 2 + 0.5
                utility = np.clip(1 - lam * (0.4 + 0.4 * factor[router]) + 0.02 * seed, 0, 1)
                curves.append({"run_id": run_id, "router": router, "seed": seed, "family": family,
                               "cost": cost.tolist(), "utility": utility.tolist()})
            for vid, category, elevation in views:
                if router == "scout":
                    chosen = "lathe" if category in ("Can", "Bottle") and elevation < 80 else "support-extrude"
                else:
                    chosen = DEPENDENT[int(rng.integers(2))]
                best = "lathe" if category == "Can" else "support-extrude"
                choices.append({"run_id": run_id, "router": router, "seed": seed, "view_id": vid,
                                "chosen": best if router == "oracle" else chosen, "best": best})
    return evaluations, curves, choices


def build_test_warehouse(data_dir: Path) -> Warehouse:
    """A toy warehouse: 3 valid objects (one per category) + 1 invalid, 3 rendered views each, 2 dependent
    models and a scanner with PLY reconstructions, two metrics, and two evaluation runs of dcd."""
    wh = Warehouse(data_dir)
    files = data_dir / "files"
    files.mkdir()
    rng = np.random.default_rng(0)
    objects, views, recons, scores, registrations, view_keys = [], [], [], [], [], []
    for name, (category, mesh) in _shapes().items():
        oid = object_id("toy", name)
        mesh_path = files / f"{name}.ply"
        mesh.export(mesh_path)
        objects.append({"object_id": oid, "dataset": "toy", "name": name, "category": category,
                        "mesh_uri": path_to_uri(mesh_path), "units": "m", "n_vertices": len(mesh.vertices),
                        "n_faces": len(mesh.faces), "watertight": True, "valid": True})
        recon_mesh = mesh.copy()
        recon_mesh.apply_scale(0.9)
        with ObjectRenderer(mesh, SIZE, SIZE) as renderer:
            for elevation in ELEVATIONS:
                view = renderer.render_view(ViewSpec("gso15", elevation, 30.0, "flash"))
                vid = view_id(oid, "gso15", elevation, 30.0, "flash", renderer.config)
                Image.fromarray(view.rgb).save(files / f"{vid}.png")
                (files / f"{vid}.json").write_text(json.dumps(view.camera.to_json()))
                views.append({"view_id": vid, "object_id": oid, "protocol": "gso15", "elevation": elevation,
                              "azimuth": 30.0, "distance": view.distance, "lighting": "flash", "width": SIZE,
                              "height": SIZE, "K": view.camera.K, "cam_to_world": view.camera.cam_to_world,
                              "image_uri": path_to_uri(files / f"{vid}.png"),
                              "camera_uri": path_to_uri(files / f"{vid}.json"), "renderer": renderer.config})
                view_keys.append((vid, category, elevation))
                for model in DEPENDENT:
                    failed = model == "support-extrude" and name == "box-1" and elevation == 85.0
                    recons.append((recon_id(vid, model, "1"), vid, oid, model, failed, recon_mesh))
        recons.append((recon_id(oid, SCANNER, "1"), None, oid, SCANNER, False, mesh))
    objects.append({"object_id": object_id("toy", "broken"), "dataset": "toy", "name": "broken", "category": "Toy",
                    "valid": False, "error": BAD_REASON})
    recon_rows = []
    for rid, vid, oid, model, failed, mesh in recons:
        uri = None
        if not failed:
            path = files / f"{rid}.ply"
            mesh.export(path)
            uri = path_to_uri(path)
        recon_rows.append({"recon_id": rid, "view_id": vid, "object_id": oid, "model": model, "model_version": "1",
                           "status": "failed" if failed else "ok", "error": "no support" if failed else None,
                           "mesh_uri": uri, "wall_s": float(rng.uniform(0.1, 2.0)),
                           "peak_mem_mb": float(rng.uniform(50, 500))})
        for metric, worst in (("dcd", 1.0), ("iou", 0.0)):
            scores.append({"recon_id": rid, "metric": metric, "metric_version": "1", "failed": failed,
                           "value": worst if failed else float(rng.uniform(0.2, 0.8)), "seconds": 0.01})
        if model == "lathe" and not failed and not registrations:  # one stored registration: placed as scored
            rc, rr = bounding_sphere(mesh.vertices)
            gc, gr = bounding_sphere(mesh.vertices / 0.9)
            registrations.append({"recon_id": rid, "method": "miniball+icp", "method_version": "1",
                                  "transform": np.eye(4), "params": {"outcome": {
                                      "recon_center": rc.tolist(), "recon_radius": rr,
                                      "gt_center": gc.tolist(), "gt_radius": gr}}})
    models = [{"model": m, "model_version": "1", "kind": "viewpoint_dependent", "inputs": ["rgb", "K"],
               "declared_costs": {"latency_s": 0.5 + j, "gpu_memory_gb": 2.0 * (j + 1)}}
              for j, m in enumerate(DEPENDENT)]
    models.append({"model": SCANNER, "model_version": "1", "kind": "view_invariant", "inputs": ["mesh"],
                   "declared_costs": {"latency_s": 9.0, "capture_s": 280.0}})
    metrics = [{"metric": "dcd", "metric_version": "1", "direction": "lower", "worst_value": 1.0},
               {"metric": "iou", "metric_version": "1", "direction": "higher", "worst_value": 0.0}]
    params = {"routers": list(ROUTERS), "seeds": list(SEEDS), "models": [*DEPENDENT, SCANNER]}
    batches = {"datasets": [{"dataset": "toy", "source": "builtin"}], "objects": objects, "views": views,
               "models": models, "reconstructions": recon_rows, "registrations": registrations, "metrics": metrics,
               "scores": scores,
               "evaluation_runs": [{"run_id": OLDER, "dataset": "toy", "metric": "dcd", "params": params,
                                    "created_at": "2024-01-01 00:00:00"},
                                   {"run_id": LATEST, "dataset": "toy", "metric": "dcd", "params": params,
                                    "created_at": "2024-06-01 00:00:00"}],
               "evaluations": [], "evaluation_curves": [], "evaluation_choices": []}
    for run, scale in ((OLDER, 3.0), (LATEST, 1.0)):
        e, c, ch = _evaluation_rows(run, scale, view_keys, rng)
        batches["evaluations"] += e
        batches["evaluation_curves"] += c
        batches["evaluation_choices"] += ch
    wh.insert_many(batches)
    return wh


class _Dom(HTMLParser):
    """Tables (by id: header rows and body rows of cell text), images, headings and paragraphs of a page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: dict[str, dict[str, list[list[str]]]] = {}
        self.images: list[str] = []
        self.h2: list[str] = []
        self.title = ""
        self.tags: list[str] = []
        self.policy: list[str] = []
        self._table = self._part = None
        self._cell: list[str] | None = None
        self._text: list[str] | None = None

    def handle_starttag(self, tag, attrs):  # noqa: ANN001 (HTMLParser's signature)
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "table":
            self._table = self.tables.setdefault(a.get("id", ""), {"head": [], "body": []})
        elif tag in ("thead", "tbody"):
            self._part = "head" if tag == "thead" else "body"
        elif tag == "tr" and self._table is not None:
            self._table[self._part].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(a["src"])
        elif tag in ("h2", "title") or (tag == "p" and a.get("class") == "policy"):
            self._text = []

    def handle_endtag(self, tag):  # noqa: ANN001
        if tag in ("td", "th") and self._cell is not None:
            self._table[self._part][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = None
        elif tag == "h2" and self._text is not None:
            self.h2.append("".join(self._text))
            self._text = None
        elif tag == "title" and self._text is not None:
            self.title, self._text = "".join(self._text), None
        elif tag == "p" and self._text is not None:
            self.policy.append("".join(self._text))
            self._text = None

    def handle_data(self, data):  # noqa: ANN001
        for sink in (self._cell, self._text):
            if sink is not None:
                sink.append(data)


def chromium() -> str:
    """The Chromium binary; installed from Debian's package when missing and running as root."""
    if Path(CHROMIUM).exists():
        return CHROMIUM
    if os.geteuid() != 0:
        pytest.fail(f"the report test needs headless Chromium at {CHROMIUM}: run `apt-get install -y chromium` as root")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    if subprocess.run(["apt-get", "install", "-y", "chromium"], env=env, capture_output=True).returncode != 0:
        subprocess.run(["apt-get", "update"], env=env, capture_output=True, check=False)
        done = subprocess.run(["apt-get", "install", "-y", "chromium"], env=env, capture_output=True, text=True)
        if done.returncode != 0:
            pytest.fail(f"could not install chromium with apt-get: {done.stderr[-2000:]}")
    return CHROMIUM


def browse(page: Path, profile: Path, *args: str) -> subprocess.CompletedProcess:
    """Run headless Chromium on the page with the given extra flags (offline, throw-away profile)."""
    command = [chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args, page.resolve().as_uri()]
    return subprocess.run(command, capture_output=True, text=True, timeout=90, check=True)


def screenshot(page: Path, png: Path, profile: Path, height: int = 2000) -> np.ndarray:
    browse(page, profile, f"--screenshot={png}", f"--window-size=1280,{height}", "--hide-scrollbars")
    return np.asarray(Image.open(png).convert("RGB"))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    wh = build_test_warehouse(root / "data")
    return wh, build_report(root / "data")


def _cells(dom: _Dom, table_id: str) -> dict[str, list[str]]:
    return {row[0]: row[1:] for row in dom.tables[table_id]["body"]}


def _mean_se(values: list[float], base: float) -> str:
    arr = np.asarray(values)
    return f"{arr.mean() / base:.4f} ± {arr.std() / np.sqrt(len(arr)) / base:.4f}"


def test_report_renders_warehouse_numbers_in_chromium(built, tmp_path):
    wh, page = built
    assert page == wh.data_dir / "report" / "index.html"
    dom = _Dom()
    dom.feed(browse(page, tmp_path / "profile", "--dump-dom").stdout)

    assert dom.title == "scout report"
    assert dom.h2 == ["Dataset", "Models", "Regret", "Deferral and AIQ", "Policy", "Experiments", "Grasping"]

    # dataset: counts and the escaped reason of the invalid object
    assert _cells(dom, "table-stages")["toy"][:4] == ["builtin", "4", "1", "9"]
    assert ["toy", "Toy", "0", "1"] in dom.tables["table-categories"]["body"]
    assert dom.tables["table-invalid"]["body"] == [["toy", "broken", BAD_REASON]]
    assert "b" not in dom.tags  # the reason's markup was escaped, not parsed

    # models: measured medians beside declared costs, and score means/medians, as the warehouse has them
    costs = _cells(dom, "table-costs")
    for model, wall, mem, runs, failures in wh.rows(
            "SELECT model, median_wall_s, median_peak_mem_mb, runs, failures FROM model_costs"):
        assert costs[model][2:7] == [str(runs), str(failures), f"{failures / runs:.4f}", f"{wall:.4f}", f"{mem:.4f}"]
    assert costs["lathe"][7:] == ["—", "2.0000", "0.5000"]  # declared capture_s, gpu_memory_gb, latency_s
    scores = _cells(dom, "table-scores")
    for j, metric in enumerate(("dcd", "iou")):
        for model, mean, median in wh.rows(
                "SELECT r.model, avg(s.value), median(s.value) FROM scores s JOIN reconstructions r USING (recon_id)"
                " WHERE s.metric = ? GROUP BY ALL", [metric]):
            assert scores[model][2 * j: 2 * j + 2] == [f"{mean:.4f}", f"{median:.4f}"]

    # regret: the latest run only, routers from the regret_summary view, MP rows normalized the same way
    regret = _cells(dom, "table-regret-0")
    assert set(dom.tables) == {"table-stages", "table-categories", "table-views", "table-invalid", "table-costs",
                               "table-scores", "table-regret-0", "table-aiq-0", "table-agreement-0"}
    subs = ("c0", "c", "c_dep")
    summary = wh.rows("SELECT router, subspace, normalized_regret, normalized_se FROM regret_summary"
                      " WHERE run_id = ? AND subspace IN ('c0', 'c', 'c_dep')", [LATEST])
    assert len(summary) == len(ROUTERS) * len(subs)
    for router, sub, value, se in summary:
        expected = f"{value:.4f}" if router == "mean" else f"{value:.4f} ± {se:.4f}"
        assert regret[router][subs.index(sub)] == expected
    for j, sub in enumerate(subs):
        rows = wh.rows("SELECT extras FROM evaluations WHERE run_id = ? AND router = 'mean' AND subspace = ?"
                       " ORDER BY seed", [LATEST, sub])
        extras = [json.loads(r[0]) for r in rows]
        base = np.mean([e["baseline_regret"] for e in extras])
        for model in (*DEPENDENT, SCANNER):
            per_seed = [e["per_model"].get(model) for e in extras]
            expected = "—" if None in per_seed else _mean_se(per_seed, base)
            assert regret[f"MP-{model}"][j] == expected
    assert regret["MP-scanner-tsdf@8"][2] == "—"

    # AIQ: mean ± SE per router and family, and the Zero router
    aiq = _cells(dom, "table-aiq-0")
    assert dom.tables["table-aiq-0"]["head"][0] == ["router", "latency", "memory"]
    for router, family, mean, se in wh.rows(
            "SELECT router, subspace, avg(aiq), stddev_pop(aiq) / sqrt(count(*)) FROM evaluations"
            " WHERE run_id = ? AND aiq IS NOT NULL GROUP BY ALL", [LATEST]):
        assert aiq[router][("latency", "memory").index(family)] == f"{mean:.4f} ± {se:.4f}"
    zero = [0.40 + 0.01 * s for s in SEEDS]
    assert aiq["Zero router"][0] == _mean_se(zero, 1.0)

    # policy: agreement with the oracle, and the generated reading of scout's choices
    agreement = _cells(dom, "table-agreement-0")
    assert agreement["oracle"][:2] == ["27", "1.0000"]
    scout_agree = wh.rows("SELECT avg((chosen = best)::INTEGER) FROM evaluation_choices WHERE run_id = ?"
                          " AND router = 'scout'", [LATEST])[0][0]
    assert agreement["scout"][1] == f"{scout_agree:.4f}"
    (text,) = dom.policy
    assert "scout chooses lathe most on Bottle and Can; support-extrude most on Box." in text
    assert "lathe most from 35° and 60°; support-extrude most from 85°" in text
    assert "on Bottle the truly best model is most often support-extrude (scout picks lathe most)" in text

    # images: every src exists next to the page, and the page as drawn is not blank
    models = [m for (m,) in wh.rows("SELECT model FROM current_models")]
    assert len(dom.images) == 1 + len(models) + 2 + 2  # contact sheet, one sheet per model, deferral, policy
    assert {f"figures/model_{m}.png" for m in models} <= set(dom.images)
    for src in dom.images:
        assert (page.parent / src).is_file(), src
        picture = np.asarray(Image.open(page.parent / src).convert("L"), dtype=float)
        assert picture.std() > 5, src
    shot = screenshot(page, tmp_path / "shot.png", tmp_path / "profile")
    assert shot.shape == (2000, 1280, 3) and shot.std() > 20


def test_contact_sheet_shows_views_and_renders_of_each_model(built):
    wh, page = built
    sheet = np.asarray(Image.open(page.parent / "figures" / "contact_sheet.png").convert("L"), dtype=float)
    tile = 150
    rows, cols = sheet.shape[0] // (tile + 14), sheet.shape[1] // tile
    assert (rows, cols) == (3, 1 + len(DEPENDENT) + 1)
    for r in range(rows):
        for c in range(cols):
            patch = sheet[r * (tile + 14): r * (tile + 14) + tile, c * tile: (c + 1) * tile]
            assert patch.std() > 5, (r, c)  # each tile shows an object (no failed recon among the chosen views)


def test_report_degrades_without_data_and_rejects_unknown_run(tmp_path):
    Warehouse(tmp_path / "empty")
    page = build_report(tmp_path / "empty", tmp_path / "out")
    text = page.read_text()
    assert page == tmp_path / "out" / "index.html"
    assert text.count("no evaluation yet — run scout evaluate") == 3
    assert "no dataset yet — run scout datasets add" in text and "no models registered yet" in text
    with pytest.raises(MissingResourceError, match="no evaluation run 'nope'"):
        build_report(tmp_path / "empty", tmp_path / "out", run_id="nope")


def test_report_for_a_named_older_run(built, tmp_path):
    wh, _ = built
    page = build_report(wh.data_dir, tmp_path / "older", run_id=OLDER)
    dom = _Dom()
    dom.feed(page.read_text())
    value, se = wh.rows("SELECT normalized_regret, normalized_se FROM regret_summary WHERE run_id = ?"
                        " AND router = 'scout' AND subspace = 'c0'", [OLDER])[0]
    assert _cells(dom, "table-regret-0")["scout"][0] == f"{value:.4f} ± {se:.4f}"
    assert OLDER in page.read_text() and LATEST not in page.read_text()


def test_report_is_rebuilt_only_when_the_warehouse_changes(built, tmp_path):
    import shutil

    wh, _ = built
    data = tmp_path / "copy"
    shutil.copytree(wh.data_dir, data)
    page = build_report(data)  # the copied page's stamp names the same state: kept
    first = page.stat().st_mtime_ns
    assert build_report(data).stat().st_mtime_ns == first
    Warehouse(data).insert("datasets", [{"dataset": "extra", "source": "folder", "root_uri": None, "params": {}}])
    rebuilt = build_report(data)
    assert rebuilt.stat().st_mtime_ns != first and (data / "report" / ".state").is_file()


def test_model_sheets_draw_a_shared_ground_truth_once(tmp_path, monkeypatch):
    """Every model's sheet shows the same ground truth from the same camera: one cache, one rendering."""
    import report.sheets as figures_module
    from report.sheets import SheetCell, SheetRow, write_contact_sheet
    from scout.render.camera import Camera

    mesh_path = tmp_path / "box.ply"
    trimesh.creation.box((0.1, 0.08, 0.06)).export(mesh_path)
    K = np.array([[80.0, 0, 32], [0, 80.0, 32], [0, 0, 1]])
    c2w = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV axes: looking down -z from above the box
    c2w[:3, 3] = (0.0, 0.0, 0.5)
    camera = Camera(K, c2w, 64, 64, 0.05, 2.0)
    truth = SheetCell("ground truth", mesh_uri=path_to_uri(mesh_path))
    drawn = []
    real_tile = figures_module._tile

    def counting_tile(cell, cam):
        drawn.append(cell.label)
        return real_tile(cell, cam)

    monkeypatch.setattr(figures_module, "_tile", counting_tile)
    cache: dict = {}
    for model in ("a", "b", "c"):
        write_contact_sheet([SheetRow(camera, (SheetCell(model, mesh_uri=path_to_uri(mesh_path)), truth))],
                            tmp_path / f"model_{model}.png", tile=64, cache=cache)
    assert drawn.count("ground truth") == 1 and len(drawn) == 4
    sheets = [np.asarray(Image.open(tmp_path / f"model_{m}.png")) for m in ("a", "c")]
    assert np.array_equal(sheets[0][:, 64:], sheets[1][:, 64:]) and sheets[0][:64, 64:].std() > 5


def test_report_flow_draws_the_figures_as_tasks_into_the_same_page(built, tmp_path, prefect_server):
    """The pipeline's form of the report: every figure a Prefect task on a Dask worker process (not a thread: an
    EGL context is bound to the thread that made it), the PNGs returned and written by the flow; the same page."""
    from flows.environment import dask_task_runner
    from report.tasks import report_flow

    wh, page = built
    flow = report_flow.with_options(task_runner=dask_task_runner(workers=1))
    summary = flow(data_dir=str(wh.data_dir), out_dir=str(tmp_path / "tasks"))
    assert summary["stage"] == "report" and summary["computed"] == 1
    drawn = Path(summary["path"])
    assert drawn.read_bytes() == page.read_bytes()
    for png in (page.parent / "figures").iterdir():
        assert (drawn.parent / "figures" / png.name).read_bytes() == png.read_bytes(), png.name
