"""`scout experiment grasp` (the paper's Table 5) and `scout experiment pick` (its Table 7, in simulation)."""

from __future__ import annotations

from typing import Optional

import typer

from cli.context import State, console, warehouse
from cli.experiment import experiment_app
from cli.options import Dataset, DaskAddress, Workers, split_list
from cli.output import print_stage_summary


Objects = typer.Option(None, help="Comma-separated object names (default: the paper's objects in the warehouse).")
Models = typer.Option(None, help="Comma-separated models (default: every viewpoint-dependent model scored).")
Metric = typer.Option("dcd", help="The metric the router is trained on.")
Router = typer.Option("scout", help="The router whose choices the tables show.")
Settings = typer.Option(None, "--set", help="Router setting, <router>.<setting>=<value> (repeatable).")
Views = typer.Option(1, min=1, max=100, help="Experiment views per object (its first by view id).")


def _common(objects: str | None, models: str | None, metric: str, router: str, settings: list[str] | None,
            extractor: str, dataset: str | None, paper: tuple[str, ...]) -> dict:
    """Parameters both flows share, checked before Prefect and Dask start (objects, models, router settings)."""
    from flows.checks import check_dataset, check_extractor, check_metrics, check_routers
    from flows.grasp import experiment_objects
    from flows.pool import select_models
    from scout.routing.registry import check_overrides
    from scout.routing.settings import parse_assignments

    wh = warehouse()
    check_dataset(wh, dataset)
    experiment_objects(wh, split_list(objects) if objects else None, dataset, paper)
    if models:
        select_models(split_list(models), wh)
    check_metrics([metric])
    check_routers([router])
    check_extractor(wh, extractor, dataset)
    overrides = parse_assignments(settings or [])
    check_overrides(overrides)
    return {"objects": split_list(objects) if objects else None, "models": split_list(models) if models else None,
            "metric": metric, "router": router, "router_settings": overrides, "extractor": extractor,
            "dataset": dataset}


def _run(flow_fn, params: dict, dask_address: str | None, workers: int) -> None:
    from cli.stages import missing_features_first
    from flows.run import run_flows

    stages = missing_features_first(warehouse(), params["extractor"], params["dataset"], "experiment")
    *computed, summary = run_flows(State.data_dir, [*stages, (flow_fn, params)], dask_address, workers)
    for features_summary in computed:
        print_stage_summary(features_summary)
    console.print(f"{summary['stage']}: table {summary['table']} (experiment {summary['experiment_id']})")
    print_stage_summary(summary)  # rows (scores, choices, picks) and figures added; exit status 1 if any failed


@experiment_app.command("grasp")
def grasp(objects: Optional[str] = Objects, models: Optional[str] = Models, metric: str = Metric,
          router: str = Router, settings: Optional[list[str]] = Settings, views_per_object: int = Views,
          extractor: str = typer.Option("handcrafted", help="Feature extractor."), dataset: Dataset = None,
          seed: int = typer.Option(0, min=0, help="Router training seed."),
          dask_address: DaskAddress = None, workers: Workers = 2) -> None:
    """Table 5: per object and model, the grasp collision rate / mesh-IoU of 100 Robotiq 2F-85 grasps planned on
    the registered reconstruction and checked on the ground truth, and the model the router picks with the view
    held out (novel view) or the whole object held out (novel object); a figure per object. Scores what is missing
    on these objects first; writes results/grasp/table5.md and figures/."""
    from flows.grasp import TABLE5_OBJECTS, grasp_experiment_flow

    params = _common(objects, models, metric, router, settings, extractor, dataset, TABLE5_OBJECTS)
    _run(grasp_experiment_flow, {**params, "views_per_object": views_per_object, "seed": seed}, dask_address,
         workers)


@experiment_app.command("pick")
def pick(objects: Optional[str] = Objects, models: Optional[str] = Models, metric: str = Metric,
         router: str = Router, settings: Optional[list[str]] = Settings, views_per_object: int = Views,
         attempts: int = typer.Option(5, min=1, max=100, help="Grasps executed per view (drawn from those planned)."),
         proposals: int = typer.Option(100, min=1, max=1000, help="Franka grasps planned per reconstruction."),
         extractor: str = typer.Option("handcrafted", help="Feature extractor."), dataset: Dataset = None,
         seed: int = typer.Option(0, min=0, help="Seed of the router, the planner and the draw."),
         dask_address: DaskAddress = None, workers: Workers = 2) -> None:
    """Table 7 in simulation: per model and object, the success of ATTEMPTS Franka grasps planned on the registered
    reconstruction and executed on the ground truth in PyBullet (lift 10 cm, hold 1 s), and the same for the
    router's choices. Writes results/grasp/table7.md."""
    from flows.grasp import TABLE7_OBJECTS, pick_experiment_flow

    params = _common(objects, models, metric, router, settings, extractor, dataset, TABLE7_OBJECTS)
    _run(pick_experiment_flow, {**params, "views_per_object": views_per_object, "attempts": attempts,
                                "n_proposals": proposals, "seed": seed}, dask_address, workers)
