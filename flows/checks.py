"""Checks of a stage's inputs that need no cluster, run before Prefect and Dask start (those take ~13 s):
catalog counts and units, unknown datasets, models, metrics, routers, extractors, subspaces, cost families and
seeds, and too few objects for the routers' folds. The flows repeat the ones that need no warehouse (deployments
skip the CLI)."""

from __future__ import annotations

from collections.abc import Sequence

from scout.errors import InvalidInputError
from warehouse import Warehouse
from warehouse.lookups import dataset_names, fully_scored_objects


def check_catalog_options(source: str, objects: int | None, limit: int | None, units: str | None) -> None:
    """Counts of at least one object, and units only where a source takes them (a folder of meshes)."""
    for option, value in (("--objects", objects), ("--limit", limit)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise InvalidInputError(f"{option} must be a whole number >= 1, got {value!r}")
    if objects is not None and source != "builtin":
        raise InvalidInputError(f"--objects is the size of a builtin dataset; for {source!r} use --limit")
    if units is not None and source != "folder":
        raise InvalidInputError(f"--units applies to folder datasets (source {source!r} has its own units)")


def check_dataset(wh: Warehouse, dataset: str | None) -> None:
    """``dataset`` (when given) is one the warehouse holds."""
    if dataset is None:
        return
    known = dataset_names(wh)
    if dataset not in known:
        raise InvalidInputError(f"unknown dataset {dataset!r}; the warehouse has {known or 'none'} "
                                "(see `scout datasets list`, add one with `scout datasets add`)")


def check_metrics(names: Sequence[str]) -> None:
    from scout.metrics.registry import get_metric

    for name in names:
        get_metric(name)


def check_routers(names: Sequence[str]) -> None:
    from scout.routing.registry import check_router_name

    for name in names:
        check_router_name(name)


def check_evaluation_options(subspaces: Sequence[str] | None, families: Sequence[str] | None,
                             seeds: Sequence[int] | None) -> None:
    """Subspaces, cost families and seeds the evaluation protocol knows (None: its defaults)."""
    from scout.routing.evaluation.deferral import FAMILIES
    from scout.routing.evaluation.grids import SUBSPACES

    for what, given, known in (("subspaces", subspaces, SUBSPACES), ("cost families", families, FAMILIES)):
        unknown = sorted(set(given or ()) - set(known))
        if unknown:
            raise InvalidInputError(f"unknown {what} {unknown}; use {', '.join(known)} or all")
    if seeds is not None:
        if not seeds:
            raise InvalidInputError("no seeds given; pass seeds like 50-199 or 50,51")
        bad = sorted({s for s in seeds if isinstance(s, bool) or not isinstance(s, int) or s < 0})
        if bad:
            raise InvalidInputError(f"seeds must be integers >= 0, got {bad[:5]}")


def check_extractor(wh: Warehouse, extractor: str, dataset: str | None) -> tuple[str, str]:
    """(name, version) of the features to train or evaluate on; raises for an unknown extractor."""
    from warehouse.matrix import resolve_extractor

    return resolve_extractor(wh, extractor, dataset)


def training_objects(wh: Warehouse, metric: str, dataset: str | None) -> list[str]:
    """Per training row, its object name; raises when ``metric`` has no complete row to train on."""
    names = fully_scored_objects(wh, metric, dataset)
    if not names:
        where = f" in dataset {dataset!r}" if dataset else ""
        raise InvalidInputError(f"no view has a {metric} score for every scored model{where}; run `scout score` "
                                "(or import data) first")
    return names


def check_training_folds(wh: Warehouse, metric: str, dataset: str | None, router: str) -> None:
    """A router that cross-validates over objects (SCOUT: 5 folds) gets at least as many objects as folds."""
    from scout.routing.registry import make_router

    folds = make_router(router, metric=metric).params.get("cv_folds")
    objects = set(training_objects(wh, metric, dataset))
    if folds is not None and len(objects) < int(folds):
        raise InvalidInputError(f"{router} estimates its weights by {folds}-fold cross-validation over objects, but "
                                f"{len(objects)} objects have {metric} scores{f' in {dataset!r}' if dataset else ''}; "
                                "add objects (scout datasets add, then the stages up to scout score)")


def check_evaluation_split(wh: Warehouse, metric: str, dataset: str | None, split: str, seeds: Sequence[int]) -> None:
    """The seeds' object-disjoint split (test + 5 train/val folds) can be drawn from the scored objects (its sizes
    depend on the object count only, so the first seed stands for all)."""
    from scout.routing.evaluation.splits import SPLITS, make_split

    if split not in SPLITS:
        raise InvalidInputError(f"unknown split {split!r}; use one of {', '.join(SPLITS)}")
    objects = training_objects(wh, metric, dataset)
    try:
        make_split(split, objects, seeds[0] if seeds else 0)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{len(set(objects))} objects have {metric} scores"
                                f"{f' in {dataset!r}' if dataset else ''}, too few for the evaluation split: "
                                f"{exc}") from None
