"""Flows `experiment-grasp` (the paper's Table 5) and `experiment-pick` (Table 7 in simulation).

Both score what their objects lack (the route metric, and for Table 5 the grasp metrics and mesh-IoU, which
registers unregistered reconstructions), route each experiment view with a router fitted without it (novel view:
its viewpoint held out; novel object: its object held out), one Dask task per fit; the pick flow then executes
simulated Franka picks, one task per object. Only this process writes the warehouse; every part is planned by
an ANTI JOIN, so a rerun computes nothing new. Tables and figures go to ``<data-dir>/results/grasp/``.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from prefect import flow

from flows.collect import collect
from flows.score import balanced_tasks, metric_rows, plan_score, select_metrics
from report.grasp import pick_table, results_markdown, table5
from schemas.rows import GraspExperimentRow
from scout.atomic import ensure_dir, write_bytes_atomic
from scout.errors import InvalidInputError
from scout.ids import check_safe_name, stable_hash
from scout.grasp.proposals import SamplerSettings
from scout.register import RegistrationConfig
from scout.routing.registry import RouterSettings
from scout.routing.runtime.artifact import data_fingerprint
from tasks.evaluate import write_eval_data_task
from tasks.grasp import choose_held_out_task, object_figure_task, pick_object_task
from tasks.score import score_object_cells
from warehouse import Warehouse
from warehouse.grasp_queries import (choices, grasp_cells, missing_choices, missing_picks, pick_cells,
                                     view_images, view_reconstructions)
from warehouse.lookups import valid_objects
from warehouse.matrix import load_training_data, resolve_extractor
from warehouse.views import refresh_wide_views

# The paper's objects in the ycb-pip scans: Table 5's ten (two cups) and Table 7's five (ball: the tennis ball).
TABLE5_OBJECTS = ("005_tomato_soup_can", "065-c_cups", "063-a_marbles", "002_master_chef_can", "010_potted_meat_can",
                  "065-b_cups", "056_tennis_ball", "061_foam_brick", "035_power_drill", "033_spatula")
TABLE7_OBJECTS = ("035_power_drill", "056_tennis_ball", "005_tomato_soup_can", "065-c_cups", "025_mug")
TABLE5_METRICS = ("grasp_collision", "iou", "grasp_success")
SETTINGS = ("novel_view", "novel_object")


def results_dir(data_dir: Path) -> Path:
    folder = Path(data_dir) / "results" / "grasp"
    ensure_dir(folder)
    return folder


def experiment_objects(wh: Warehouse, names: list[str] | None, dataset: str | None, paper: tuple[str, ...]
                       ) -> list[dict]:
    """The valid objects named (each must exist), or the paper's objects that are in the warehouse."""
    found = [o for o in valid_objects(wh, dataset) if o["name"] in (names or paper)]
    if names:
        absent = sorted(set(names) - {o["name"] for o in found})
        if absent:
            raise InvalidInputError(f"objects {absent} are not valid objects of the warehouse"
                                    f"{f' (dataset {dataset!r})' if dataset else ''}; `scout sql \"SELECT name FROM "
                                    "objects\"` lists them")
    if not found:
        raise InvalidInputError(f"none of the paper's objects ({', '.join(paper)}) is in the warehouse; add the "
                                "ycb-pip scans (`scout datasets add ycb-pip`) or name objects with --objects")
    return found


def score_objects(wh: Warehouse, metric_names: list[str], objects: list[dict]) -> dict:
    """Register and score the missing cells of ``metric_names`` on ``objects`` only (as `scout score` does)."""
    chosen = select_metrics(metric_names)
    wh.insert("metrics", metric_rows(chosen))
    by_id = {o["object_id"]: o for o in objects}
    plan = {oid: cells for oid, cells in plan_score(wh, chosen).items() if oid in by_id}
    tasks = balanced_tasks(plan)
    futures = [score_object_cells.submit(by_id[oid], cells, 0) for oid, cells in tasks]

    def store(result: dict) -> int:  # an object's registrations and scores land together or not at all
        return wh.insert_many({"registrations": result["registrations"], "scores": result["scores"]}).get("scores", 0)

    done = collect(futures, [by_id[oid]["name"] for oid, _ in tasks], store, "grasp-score",
                   [len(cells) for _, cells in tasks], "reconstructions")
    refresh_wide_views(wh, [m.name for m in chosen])
    return {"scores": done.stored, "failures": done.failures}


@dataclass(frozen=True)
class Routing:
    """The experiment's views (k per object), the table's models, and the id of their routers' choices."""

    routing_id: str
    view_ids: list[str]
    models: list[str]
    computed: int
    failures: list[str]


def experiment_rows(view_ids: np.ndarray, objects: np.ndarray, names: list[str], per_object: int) -> dict[str, list]:
    """Object name -> the first ``per_object`` matrix rows of it by view_id (a hash: an arbitrary, fixed draw)."""
    out: dict[str, list[int]] = {}
    for name in names:
        rows = sorted(np.flatnonzero(objects == name), key=lambda i: view_ids[i])
        if rows:
            out[name] = rows[:per_object]
    return out


def route_views(wh: Warehouse, objects: list[dict], models: list[str] | None, metric: str, router: str,
                overrides: dict, extractor: str, dataset: str | None, per_object: int, seed: int) -> Routing:
    """Choices of ``router`` (trained on ``metric``) on the experiment's views in both settings, fitting only where
    a (view, setting) choice is missing."""
    ext = resolve_extractor(wh, extractor, dataset)
    if models is None:
        full = load_training_data(wh, metric, *ext, dataset)
        models = [m for m, k in zip(full.models, full.kinds) if k == "viewpoint_dependent"]
    data = load_training_data(wh, metric, *ext, dataset, models=models)
    names = [o["name"] for o in objects]
    chosen_rows = experiment_rows(data.view_ids, data.objects, names, per_object)
    if not chosen_rows:
        raise InvalidInputError(f"no view of {names} has {metric} scores for all of {models} and {ext[0]} features; "
                                "run the stages up to `scout score` and `scout features` on them")
    fingerprint = data_fingerprint(data.X, data.S, data.objects.astype(str))
    RouterSettings(metric=metric, overrides=overrides)(router)  # a bad router or setting fails here, once
    routing_id = "grasp_" + stable_hash(router, overrides, metric, ext, fingerprint, models, seed)
    view_ids = [str(data.view_ids[i]) for rows in chosen_rows.values() for i in rows]
    todo = set(missing_choices(wh, routing_id, [(v, s) for v in view_ids for s in SETTINGS]))
    fits = held_out_fits(wh, data, chosen_rows, todo)
    if not fits:
        return Routing(routing_id, view_ids, models, 0, [])
    uri = write_eval_data_task(data, fingerprint, str(wh.artifacts_dir))
    futures = [choose_held_out_task.submit(uri, train, test, setting, router, metric, overrides, seed, routing_id)
               for setting, train, test in fits]
    done = collect(futures, [f"{setting} fit {i}" for i, (setting, _, _) in enumerate(fits)],
                   lambda rows: wh.insert("grasp_choices", rows), "grasp-route", unit="fits")
    return Routing(routing_id, view_ids, models, done.stored, done.failures)


def held_out_fits(wh: Warehouse, data, chosen_rows: dict[str, list[int]], todo: set[tuple[str, str]]
                  ) -> list[tuple[str, list[int], list[int]]]:
    """(setting, train rows, test rows) per fit: one per object (novel object: every row of it held out) and one
    per view (novel view: the rows of its viewpoint, any lighting, held out), where a choice is missing."""
    positions = dict((v, (o, e, a)) for v, o, e, a in wh.rows(
        "SELECT view_id, object_id, elevation, azimuth FROM views WHERE list_contains(?, view_id)",
        [data.view_ids.tolist()]))
    place = np.array([str(positions.get(str(v))) for v in data.view_ids])
    fits = []
    for name, rows in chosen_rows.items():
        test = [i for i in rows if (str(data.view_ids[i]), "novel_object") in todo]
        if test:
            fits.append(("novel_object", np.flatnonzero(data.objects != name).tolist(), test))
        for i in rows:
            if (str(data.view_ids[i]), "novel_view") in todo:
                fits.append(("novel_view", np.flatnonzero(place != place[i]).tolist(), [int(i)]))
    return fits


def record_experiment(wh: Warehouse, kind: str, routing: Routing, params: dict) -> str:
    """The experiment's row (kept if it exists: same id, same experiment)."""
    experiment_id = f"{kind}_" + stable_hash(kind, routing.routing_id, routing.view_ids, routing.models, params)
    wh.insert("grasp_experiments", [GraspExperimentRow(
        experiment_id=experiment_id, kind=kind, routing_id=routing.routing_id,
        params={**params, "view_ids": routing.view_ids, "models": routing.models}).to_row()])
    return experiment_id


@flow(name="experiment-grasp", log_prints=True)
def grasp_experiment_flow(data_dir: str, objects: list[str] | None = None, dataset: str | None = None,
                          models: list[str] | None = None, metric: str = "dcd", router: str = "scout",
                          router_settings: dict | None = None, extractor: str = "handcrafted",
                          views_per_object: int = 1, seed: int = 0) -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    objs = experiment_objects(wh, objects, dataset, TABLE5_OBJECTS)
    scored = score_objects(wh, [metric, *TABLE5_METRICS], objs)
    routing = route_views(wh, objs, models, metric, router, router_settings or {}, extractor, dataset,
                          views_per_object, seed)
    params = {"objects": [o["name"] for o in objs], "metric": metric, "router": router,
              "router_settings": router_settings or {}, "extractor": extractor, "seed": seed}
    experiment_id = record_experiment(wh, "grasp", routing, params)
    figures = draw_figures(wh, objs, routing, experiment_id)
    with wh.connect(read_only=True) as con:
        cells = grasp_cells(con, routing.view_ids, routing.models, list(TABLE5_METRICS))
        picked = choices(con, routing.routing_id, routing.view_ids)
    out = results_dir(wh.data_dir)
    tables = [table5(cells, picked, routing.models, ("grasp_collision", "iou")),
              table5(cells, picked, routing.models, ("grasp_success",))]
    write_bytes_atomic(out / "table5.md", results_markdown(
        "Grasp collision rate (lower is better) / mesh-IoU (higher is better)", tables[0], experiment_id, params,
        extra=[("Grasp success proxy (higher is better)", tables[1])], figures=figures).encode())
    failures = scored["failures"] + routing.failures + figures["failures"]
    return {"stage": "experiment grasp", "computed": scored["scores"] + routing.computed + len(figures["drawn"]),
            "experiment_id": experiment_id, "table": str(out / "table5.md"), "failed": len(failures),
            "failures": failures, "seconds": round(time.perf_counter() - start, 2)}


def draw_figures(wh: Warehouse, objects: list[dict], routing: Routing, experiment_id: str) -> dict:
    """One figure per object (its first experiment view), drawn only if its file is not there yet."""
    folder = results_dir(wh.data_dir) / "figures"
    ensure_dir(folder)
    cells = view_reconstructions(wh, routing.view_ids, routing.models, RegistrationConfig().version)
    with wh.connect(read_only=True) as con:
        picked = choices(con, routing.routing_id, routing.view_ids)
    by_view: dict[str, list[dict]] = defaultdict(list)
    for cell in cells:
        by_view[cell["view_id"]].append(cell)
    images = view_images(wh, routing.view_ids)
    names, jobs = {}, []
    for obj in objects:
        view = next((v for v in routing.view_ids if by_view[v] and by_view[v][0]["object_id"] == obj["object_id"]),
                    None)
        if view is None:
            continue
        name = f"{check_safe_name(obj['name'], 'object name')}-{experiment_id[-8:]}.png"
        names[obj["name"]] = name
        if not (folder / name).is_file():
            chosen = {s: m for v, s, m in picked if v == view}
            jobs.append((name, object_figure_task.submit(obj, images.get(view), by_view[view], chosen,
                                                         "robotiq-2f85", 100, 0)))
    drawn = []  # the PNGs are written once all are drawn (files, not rows: nothing to store as each finishes)
    done = collect([f for _, f in jobs], [n for n, _ in jobs], lambda png: 1, "grasp-figures", unit="figures")
    for i, (name, future) in enumerate(jobs):
        if i not in done.failed_index:
            write_bytes_atomic(folder / name, future.result())
            drawn.append(name)
    return {"files": names, "drawn": drawn, "failures": done.failures}


def pick_version(attempts: int, n_proposals: int, seed: int) -> tuple[str, dict]:
    """The pick rows' version (every physics, sampler and protocol setting) and those settings."""
    from scout.grasp.physics import PickSettings  # PyBullet: imported where picks are planned

    params = {"attempts": attempts, "n_proposals": n_proposals, "seed": seed, "physics": asdict(PickSettings()),
              "sampler": SamplerSettings(approach_distance=PickSettings().approach_distance).params(),
              "gripper": "franka"}
    return "pick_" + stable_hash(params), params


@flow(name="experiment-pick", log_prints=True)
def pick_experiment_flow(data_dir: str, objects: list[str] | None = None, dataset: str | None = None,
                         models: list[str] | None = None, metric: str = "dcd", router: str = "scout",
                         router_settings: dict | None = None, extractor: str = "handcrafted",
                         views_per_object: int = 1, attempts: int = 5, n_proposals: int = 100, seed: int = 0) -> dict:
    start = time.perf_counter()
    wh = Warehouse(Path(data_dir))
    objs = experiment_objects(wh, objects, dataset, TABLE7_OBJECTS)
    scored = score_objects(wh, [metric], objs)
    routing = route_views(wh, objs, models, metric, router, router_settings or {}, extractor, dataset,
                          views_per_object, seed)
    version, settings = pick_version(attempts, n_proposals, seed)
    cells = view_reconstructions(wh, routing.view_ids, routing.models, RegistrationConfig().version)
    todo = missing_picks(wh, version, sorted({c["recon_id"] for c in cells}))
    by_object: dict[str, dict[str, dict]] = defaultdict(dict)
    for cell in cells:
        if cell["recon_id"] in todo:
            by_object[cell["object_id"]][cell["recon_id"]] = cell  # a view-invariant mesh once per object
    by_id = {o["object_id"]: o for o in objs}
    futures = [pick_object_task.submit(by_id[oid], list(group.values()), attempts, seed, n_proposals, version,
                                       settings) for oid, group in by_object.items()]
    done = collect(futures, [by_id[oid]["name"] for oid in by_object], lambda rows: wh.insert("grasp_picks", rows),
                   "grasp-pick", [len(g) for g in by_object.values()], "reconstructions")
    params = {"objects": [o["name"] for o in objs], "metric": metric, "router": router,
              "router_settings": router_settings or {}, "extractor": extractor, "pick_version": version,
              **{k: settings[k] for k in ("attempts", "n_proposals", "seed")}}
    experiment_id = record_experiment(wh, "pick", routing, params)
    with wh.connect(read_only=True) as con:
        picks = pick_cells(con, version, routing.view_ids, routing.models)
        picked = choices(con, routing.routing_id, routing.view_ids)
    out = results_dir(wh.data_dir)
    write_bytes_atomic(out / "table7.md", results_markdown(
        f"Simulated Franka pick success ({attempts} grasps per view, planned on the reconstruction, executed on the "
        "ground truth)", pick_table(picks, picked, routing.models), experiment_id, params).encode())
    return {"stage": "experiment pick", "computed": scored["scores"] + routing.computed + done.stored,
            "experiment_id": experiment_id, "table": str(out / "table7.md"), "failed": done.failed_units,
            "failures": scored["failures"] + routing.failures + done.failures,
            "seconds": round(time.perf_counter() - start, 2)}
