"""The grasp experiments' tasks: a router fitted without the held-out views and its choice on them, simulated
Franka picks of one object's reconstructions, and one object's figure (issue 18). Each returns rows or bytes;
the flow stores them."""

from __future__ import annotations

import io
import time

import numpy as np
import trimesh

from schemas.rows import GraspChoiceRow, GraspPickRow
from scout.catalog.mesh_io import load_object_mesh
from scout.errors import ScoutError
from scout.grasp import get_gripper, propose
from scout.grasp.collision import GripperCollisionChecker
from scout.grasp.placement import place_in_world
from scout.grasp.surface import MeshQuery
from scout.register import Registration
from scout.routing.registry import RouterSettings
from tasks.artifacts import read_bytes, read_png
from tasks.evaluate import load_eval_data, torch_threads
from tasks.memory import worker_task


def choose_held_out(data_uri: str, train: list[int], test: list[int], setting: str, router: str, metric: str,
                    overrides: dict, seed: int, routing_id: str) -> list[dict]:
    """Fit ``router`` on the matrix rows ``train`` and store its zero-cost (C0) choice on each row of ``test``."""
    torch_threads()
    data = load_eval_data(data_uri)
    rows = np.asarray(train)
    fitted = RouterSettings(metric=metric, overrides=overrides)(router).fit(
        data["X"][rows], data["S"][rows], data["objects"][rows], data["categories"][rows], list(data["kinds"]),
        bool(data["higher_is_better"]), seed, names=list(data["models"]))
    models = list(data["models"])
    picked = fitted.select(data["X"][np.asarray(test)], np.zeros(len(models)))
    return [GraspChoiceRow(routing_id=routing_id, view_id=str(data["view_ids"][i]), setting=setting, router=router,
                           metric=metric, chosen=models[int(c)], n_train=len(train)).to_row()
            for i, c in zip(test, picked)]


def load_mesh(uri: str) -> trimesh.Trimesh:
    """A stored reconstruction (PLY) as it was written."""
    return trimesh.load(io.BytesIO(read_bytes(uri)), file_type="ply", process=False, force="mesh")


def stored_registration(row: dict) -> Registration:
    return Registration(transform=np.asarray(row["transform"], float).reshape(4, 4), method=row["method"],
                        version=row["method_version"], params=row["params"], chamfer_before=float("nan"),
                        chamfer_after=float("nan"), seconds=0.0)


class _Unusable(ScoutError):
    """A cell without a usable reconstruction: it counts as failed, with this reason."""


def placed_reconstruction(cell: dict) -> trimesh.Trimesh:
    """The cell's reconstruction in the ground truth's world frame, or a ScoutError saying why there is none."""
    if cell["status"] != "ok" or not cell["mesh_uri"]:
        raise _Unusable(f"the reconstruction {cell['status']}")
    if cell["registration"] is None:
        raise _Unusable("no stored registration (`scout experiment` scores the route metric first; it failed here)")
    return place_in_world(load_mesh(cell["mesh_uri"]), stored_registration(cell["registration"]))


def pick_object(obj: dict, cells: list[dict], attempts: int, seed: int, n_proposals: int, pick_version: str,
                params: dict) -> list[dict]:
    """One grasp_picks row per reconstruction in ``cells`` of object ``obj``: plan on it, execute on the truth."""
    from scout.grasp.physics import PickSettings  # PyBullet: imported where a pick runs
    from scout.grasp.pick import pick_success_rate

    truth = load_object_mesh(obj["mesh_uri"], None, obj.get("units") or "m")
    out = []
    for cell in cells:
        start = time.process_time()
        try:
            rate = pick_success_rate(placed_reconstruction(cell), truth, attempts, seed, n_proposals, PickSettings())
        except (ScoutError, ValueError) as exc:  # an unusable mesh picks nothing, with the reason kept
            out.append(GraspPickRow(recon_id=cell["recon_id"], pick_version=pick_version, attempts=attempts,
                                    successes=0, executed=0, failed=True, error=str(exc)[:500],
                                    cpu_s=time.process_time() - start, params=params).to_row())
            continue
        out.append(GraspPickRow(recon_id=cell["recon_id"], pick_version=pick_version, attempts=attempts,
                                successes=rate.successes, executed=len(rate.results), failed=False,
                                rises=[r.rise for r in rate.results], cpu_s=time.process_time() - start,
                                params=params).to_row())
    return out


def object_figure(obj: dict, image_uri: str | None, cells: list[dict], chosen: dict[str, str], gripper: str,
                  n: int, seed: int) -> bytes:
    """The paper's per-object figure as PNG bytes: input view, each model's reconstruction (SCOUT's choices marked),
    proposals on the novel-object choice, and the same proposals on the ground truth (colliding ones red)."""
    from tasks.grasp_figures import draw_object_figure

    truth = load_object_mesh(obj["mesh_uri"], None, obj.get("units") or "m")
    placed: dict[str, trimesh.Trimesh | None] = {}
    for cell in cells:
        try:
            placed[cell["model"]] = placed_reconstruction(cell)
        except (ScoutError, ValueError):
            placed[cell["model"]] = None
    plan_on = chosen.get("novel_object") or next((m for m, mesh in placed.items() if mesh is not None), None)
    grasps = propose(placed[plan_on], gripper, n=n, seed=seed) if plan_on and placed.get(plan_on) is not None else []
    poses = np.array([g.pose for g in grasps]).reshape(-1, 4, 4)
    openings = np.array([g.opening for g in grasps])
    colliding = GripperCollisionChecker(get_gripper(gripper), MeshQuery(truth)).collides(poses, openings)
    image = read_png(image_uri) if image_uri else None
    return draw_object_figure(obj["name"], image, placed, truth, chosen, plan_on, poses, openings, colliding)


choose_held_out_task = worker_task("grasp-route-held-out")(choose_held_out)
pick_object_task = worker_task("grasp-pick-object")(pick_object)
object_figure_task = worker_task("grasp-object-figure")(object_figure)
