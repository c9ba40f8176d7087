"""`scout experiment ...`: the paper's appendix analyses (proxy ablation, scalability, sweeps, policy) as Prefect
flows whose seeds fan out on Dask, their rows in the warehouse, their tables and figures as Markdown and PNG under
a results folder. Every input is checked, and the runs planned, before Prefect and Dask start; a rerun with the
same inputs computes nothing.

``experiment_app`` is the group: another analysis joins it as ``@experiment_app.command("name")``, and can run its
flow with ``run_analyses`` (checks, plan, flows, results) or on its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, List, Optional

import typer

from cli.context import State, console, warehouse
from cli.options import DaskAddress, DatasetExtractor, Workers, parse_seeds, split_list

app = typer.Typer()
experiment_app = typer.Typer(help="The paper's appendix analyses on any warehouse (tables and figures under "
                                  "<data-dir>/results/experiments/ and in the report).", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")

Metrics = Annotated[str, typer.Option(help="Comma-separated metrics, one run each.")]
Seeds = Annotated[Optional[str], typer.Option(
    help="Seeds, e.g. 50-199 or 0,1 (default: the paper's, 50-199; sweeps 0-49).")]
DatasetOpt = Annotated[Optional[str], typer.Option("--dataset", help="Only this dataset (default: all).")]
TrainDatasets = Annotated[Optional[str], typer.Option(
    help="Comma-separated datasets to train on; with --test-dataset, measured on every view of that one.")]
TestDataset = Annotated[Optional[str], typer.Option(help="The dataset measured (with --train-datasets).")]
Profile = Annotated[Optional[str], typer.Option(
    help="Router settings profile: paper-gso, paper-ycb, paper-ycb-<metric> (default: the metric's defaults).")]
SetOption = Annotated[Optional[List[str]], typer.Option(
    "--set", help="A router setting, <router>.<setting>=<value> (repeatable), e.g. --set scout.beta=0.5.")]
Scanner = Annotated[Optional[str], typer.Option(
    help="View-invariant option: measured, ridge, knn, mean, perfect, a raw score, or none (default: perfect "
         "without measured scanners, else the data as they are).")]
SplitOpt = Annotated[str, typer.Option(help="reference (the release's split) or scout.")]
Out = Annotated[Optional[Path], typer.Option(
    help="Results folder (default: <data-dir>/results/experiments); each analysis writes into <out>/<analysis>/.")]


@dataclass(frozen=True)
class Selection:
    """What every analysis shares: data, split, settings, scanner option, where results go and the cluster."""

    metrics: list[str]
    dataset: str | None = None
    train_datasets: list[str] | None = None
    test_dataset: str | None = None
    extractor: str | None = None
    split: str = "reference"
    scanner: str | None = None
    profile: str | None = None
    overrides: dict[str, str] = field(default_factory=dict)
    out: Path | None = None
    dask_address: str | None = None
    workers: int = 2

    def flow_params(self) -> dict[str, Any]:
        return {"metrics": self.metrics, "dataset": self.dataset, "train_datasets": self.train_datasets,
                "test_dataset": self.test_dataset, "extractor": self.extractor, "split": self.split,
                "scanner": self.scanner, "profile": self.profile, "overrides": self.overrides}

    @property
    def datasets(self) -> list[str | None]:
        return [*self.train_datasets, self.test_dataset] if self.train_datasets else [self.dataset]


@dataclass(frozen=True)
class Analysis:
    """One analysis to run: its name (flows.experiment.ANALYSES), variants and seeds."""

    name: str
    variants: list[dict]
    seeds: list[int]


def selection(metrics: str, dataset: str | None, train_datasets: str | None, test_dataset: str | None,
              extractor: str | None, split: str, scanner: str | None, profile: str | None, sets: list[str] | None,
              out: Path | None, dask_address: str | None, workers: int) -> Selection:
    """The shared options parsed: the scanner option as its label, --set as checked <router>.<setting> overrides."""
    from scout.routing.evaluation.scanner_option import parse_scanner
    from scout.routing.registry import RouterSettings
    from scout.routing.settings import parse_assignments

    chosen = split_list(metrics)
    if not chosen:
        raise typer.BadParameter("name at least one metric, e.g. dcd", param_hint="--metrics")
    overrides = parse_assignments(sets or [])
    for metric in chosen:
        RouterSettings(metric, profile, overrides)  # unknown profile, router, setting or value: one line, here
    return Selection(chosen, dataset, split_list(train_datasets) if train_datasets else None, test_dataset,
                     extractor, split, None if scanner is None else parse_scanner(scanner).label, profile, overrides,
                     out, dask_address, workers)


def seed_list(text: str | None, analysis: str) -> list[int]:
    from flows.experiment import DEFAULT_SEEDS

    return parse_seeds(text) if text else list(DEFAULT_SEEDS[analysis])


def check_inputs(wh, sel: Selection, analyses: list[Analysis]) -> tuple[str, str]:
    """Metrics, datasets, split, routers and extractor, before Prefect and Dask start; the extractor used."""
    from flows.checks import check_evaluation_options, check_metrics, check_routers
    from flows.evaluate import check_data_selection, data_selection
    from flows.experiment import variant_routers
    from warehouse.matrix import resolve_extractor

    check_metrics(sel.metrics)
    for job in analyses:
        check_evaluation_options(None, None, job.seeds)
        for variant in job.variants:
            check_routers(variant_routers(job.name, variant))
    for metric in sel.metrics:
        check_data_selection(wh, metric, sel.dataset, sel.train_datasets, sel.test_dataset, sel.split,
                             analyses[0].seeds)
    selected, _, _ = data_selection(sel.dataset, sel.train_datasets, sel.test_dataset, sel.split)
    return resolve_extractor(wh, sel.extractor, selected)


def features_stages(wh, sel: Selection, extractor: str) -> list[tuple]:
    """The features flow for each selected dataset whose views lack the extractor's features (computed first)."""
    from cli.stages import missing_features_first

    return [stage for name in sel.datasets for stage in missing_features_first(wh, extractor, name, "experiment")]


def run_analyses(sel: Selection, analyses: list[Analysis]) -> list[Path]:
    """Check, plan, run the flows that have missing seeds, write each analysis's results; returns the Markdown files."""
    from flows.experiment import experiment_flow, plan_experiment
    from report.experiments import write_results

    wh = warehouse()
    extractor, _ = check_inputs(wh, sel, analyses)
    params = sel.flow_params()
    stages = features_stages(wh, sel, extractor)
    features_missing = bool(stages)
    runs: dict[str, list[str]] = {}
    loaded: dict = {}  # each metric's data, loaded once for every analysis
    for job in analyses:
        if not features_missing:  # plan here, and start nothing when every seed is stored
            planned, _ = plan_experiment(wh, job.name, variants=job.variants, seeds=job.seeds, loaded=loaded,
                                         **params)
            missing = sum(len(p.missing) for p in planned)
            runs[job.name] = [p.row.run_id for p in planned]
            if not missing:
                console.print(f"experiment {job.name}: up to date ({len(planned)} runs, 0 seeds missing)")
                continue
            console.print(f"experiment {job.name}: {missing} seeds missing over {len(planned)} runs")
        stages.append((experiment_flow, {"analysis": job.name, "variants": job.variants, "seeds": job.seeds,
                                         **params}))
    summaries = []
    if stages:
        from flows.run import run_flows  # imports Prefect and starts Dask: only when there is work

        summaries = run_flows(State.data_dir, stages, sel.dask_address, sel.workers)
    for summary in summaries:
        if "run_ids" in summary:
            runs[summary["analysis"]] = summary["run_ids"]
    root = sel.out or State.data_dir / "results" / "experiments"
    read = warehouse(read_only=True)
    written = [path for job in analyses for path in write_results(read, runs.get(job.name, []), root, job.seeds)]
    for path in written:
        console.print(f"  wrote {path}")
    for summary in summaries:
        _print_summary(summary)
    return written


def _print_summary(summary: dict) -> None:
    from cli.output import print_stage_summary

    if "seeds_computed" in summary:
        summary = {**summary, "stage": f"{summary['stage']} ({summary['seeds_computed']} seeds)"}
    print_stage_summary(summary)


@experiment_app.command("proxy-ablation")
def proxy_ablation(
    metrics: Metrics = "dcd", seeds: Seeds = None, dataset: DatasetOpt = None, train_datasets: TrainDatasets = None,
    test_dataset: TestDataset = None, profile: Profile = None, sets: SetOption = None, scanner: Scanner = None,
    extractor: DatasetExtractor = None, split: SplitOpt = "reference", out: Out = None,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """SCOUT's weighted partition-function proxy against the true z, equal weights and one-hot: regret on C per
    seed, one-sided paired t-tests per metric both ways, and the improvement / deterioration counts."""
    from flows.experiment import proxy_variant

    sel = selection(metrics, dataset, train_datasets, test_dataset, extractor, split, scanner, profile, sets, out,
                    dask_address, workers)
    run_analyses(sel, [Analysis("proxy_ablation", [proxy_variant()], seed_list(seeds, "proxy_ablation"))])


@experiment_app.command()
def scalability(
    metrics: Metrics = "dcd", seeds: Seeds = None, dataset: DatasetOpt = None, train_datasets: TrainDatasets = None,
    test_dataset: TestDataset = None,
    max_scanners: int = typer.Option(100, min=0, help="K: up to this many view-invariant configurations (the "
                                                      "reference's 0, 10, 20, 50, ... up to K; C only for K ≤ 100)."),
    routers: str = typer.Option("scout,scout-nodc,zooter", help="Comma-separated routers (decoupled ones are "
                                                                "trained once, coupled ones per K)."),
    scanner_scores: str = typer.Option("graded", help="graded (i/K, the reference's) or perfect (all K perfect)."),
    profile: Profile = None, sets: SetOption = None, extractor: DatasetExtractor = None, split: SplitOpt = "reference",
    out: Out = None, dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Regret over the viewpoint-dependent models as 0 … K view-invariant configurations are added: SCOUT without
    retraining against the coupled routers retrained per K, on C0, C ∩ {c_inv = ∞} and C."""
    from flows.experiment import scalability_variant

    sel = selection(metrics, dataset, train_datasets, test_dataset, extractor, split, None, profile, sets, out,
                    dask_address, workers)
    variant = scalability_variant(max_scanners, split_list(routers), scanner_scores)
    run_analyses(sel, [Analysis("scalability", [variant], seed_list(seeds, "scalability"))])


@experiment_app.command()
def sweep(
    router: Optional[str] = typer.Option(None, help="Router whose setting is swept (default: every paper sweep)."),
    param: Optional[str] = typer.Option(None, help="Setting swept: beta, T, lr, epochs, alpha, k, ... (default: "
                                                   "the router's paper sweeps)."),
    values: Optional[str] = typer.Option(None, help="Comma-separated values (default: the paper sweep's)."),
    subspace: Optional[str] = typer.Option(None, help="c0, c or c_dep (default: the paper sweep's, else c0)."),
    metrics: Metrics = "dcd", seeds: Seeds = None, dataset: DatasetOpt = None, train_datasets: TrainDatasets = None,
    test_dataset: TestDataset = None, profile: Profile = None, sets: SetOption = None, scanner: Scanner = None,
    extractor: DatasetExtractor = None, split: SplitOpt = "reference", out: Out = None,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """One-at-a-time sweeps of a router setting (SCOUT's beta, T, lr, epochs, alpha; scout-nodc's; kNN k; LR
    alpha): regret mean ± SE over seeds per value, as the paper's sensitivity curves."""
    from flows.experiment import sweep_variants
    from scout.routing.evaluation.grids import SUBSPACES

    if subspace is not None and subspace not in SUBSPACES:
        raise typer.BadParameter(f"use one of {', '.join(SUBSPACES)}", param_hint="--subspace")
    sel = selection(metrics, dataset, train_datasets, test_dataset, extractor, split, scanner, profile, sets, out,
                    dask_address, workers)
    variants = sweep_variants(router, param, split_list(values) if values else None, subspace)
    run_analyses(sel, [Analysis("sweep", variants, seed_list(seeds, "sweep"))])


@experiment_app.command()
def policy(
    routers: str = typer.Option("scout,scout-nodc,knn,lr", help="Comma-separated routers."),
    subspaces: str = typer.Option("c0,c", help="c0 and/or c (C: grid-expected counts)."),
    metrics: Metrics = "dcd", seeds: Seeds = None, dataset: DatasetOpt = None, train_datasets: TrainDatasets = None,
    test_dataset: TestDataset = None, profile: Profile = None, sets: SetOption = None, scanner: Scanner = None,
    extractor: DatasetExtractor = None, split: SplitOpt = "reference", out: Out = None,
    dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """How often each model is chosen against truly best, by category and by elevation band, per router and
    subspace (a table per router and subspace, and bar charts)."""
    from flows.experiment import policy_variant

    sel = selection(metrics, dataset, train_datasets, test_dataset, extractor, split, scanner, profile, sets, out,
                    dask_address, workers)
    run_analyses(sel, [Analysis("policy", [policy_variant(split_list(routers), split_list(subspaces))],
                                seed_list(seeds, "policy"))])


def paper_sweeps(text: str) -> list[dict]:
    """--sweeps: 'all' (every PAPER_SWEEPS entry) or some of them by <router>.<setting>."""
    from flows.experiment import sweep_variants
    from scout.routing.evaluation.experiments.sweeps import PAPER_SWEEPS

    if text == "all":
        return sweep_variants()
    unknown = sorted(set(split_list(text)) - set(PAPER_SWEEPS))
    if unknown:
        raise typer.BadParameter(f"no paper sweep {unknown}; use all or some of {', '.join(PAPER_SWEEPS)}",
                                 param_hint="--sweeps")
    return [v for key in split_list(text) for v in sweep_variants(*key.rsplit(".", 1))]


@experiment_app.command("all")
def all_analyses(
    metrics: Metrics = "dcd", seeds: Seeds = None, dataset: DatasetOpt = None, train_datasets: TrainDatasets = None,
    test_dataset: TestDataset = None,
    max_scanners: int = typer.Option(100, min=0, help="Scalability: up to this many view-invariant configurations."),
    sweeps: str = typer.Option("all", help="Comma-separated paper sweeps (scout.beta, knn.k, ...) or all."),
    profile: Profile = None, sets: SetOption = None, scanner: Scanner = None, extractor: DatasetExtractor = None,
    split: SplitOpt = "reference", out: Out = None, dask_address: DaskAddress = None, workers: Workers = 2,
) -> None:
    """Every analysis with the paper's defaults (proxy ablation, scalability, every paper sweep, policy) on one
    Prefect API and Dask cluster, then the report rebuilt; --seeds, if given, applies to all of them."""
    from flows.experiment import policy_variant, proxy_variant, scalability_variant
    from report import build_report

    sel = selection(metrics, dataset, train_datasets, test_dataset, extractor, split, scanner, profile, sets, out,
                    dask_address, workers)
    run_analyses(sel, [Analysis("proxy_ablation", [proxy_variant()], seed_list(seeds, "proxy_ablation")),
                       Analysis("scalability", [scalability_variant(max_scanners)], seed_list(seeds, "scalability")),
                       Analysis("sweep", paper_sweeps(sweeps), seed_list(seeds, "sweep")),
                       Analysis("policy", [policy_variant()], seed_list(seeds, "policy"))])
    console.print(f"report: {build_report(State.data_dir)}")
