"""The model pool a command or flow works with: every registered model (built-ins, entry points,
$SCOUT_MODEL_RECIPES and the recipes a warehouse registered) but those the warehouse took out. Importing it loads
neither Prefect nor Dask, so `scout models ...` starts quickly."""

from __future__ import annotations

from schemas.rows import ModelRow
from scout.errors import InvalidInputError
from scout.reconstruct.contract import ModelSpec
from scout.reconstruct.registry import list_models, model_source, register_recipe
from warehouse import Warehouse
from warehouse.pool import registered_recipes, removed_models


def model_pool(wh: Warehouse | None) -> tuple[list[ModelSpec], set[str]]:
    """(the pool, the removed models): every registered model (built-ins, entry points, $SCOUT_MODEL_RECIPES and
    the recipes ``wh`` registered, each checked against its recorded hash) but those ``wh`` took out."""
    if wh is None:
        return list_models(), set()
    for _, _, path, sha256 in registered_recipes(wh):
        register_recipe(path, sha256, origin=f"recipe {path} (registered in {wh.path})")
    removed = removed_models(wh)
    return [s for s in list_models() if s.name not in removed], removed


def select_models(names: list[str] | None, wh: Warehouse | None = None) -> list[ModelSpec]:
    """The named models of the pool (every one when ``names`` is empty)."""
    pool, removed = model_pool(wh)
    specs = {s.name: s for s in pool}
    if not names:
        return list(specs.values())
    gone = sorted(set(names) & removed)
    if gone:
        raise InvalidInputError(f"models {gone} were taken out of the pool (`scout models remove`); put them back "
                                f"with `scout models add NAME` (or `--recipe FILE`) first")
    unknown = sorted(set(names) - set(specs))
    if unknown:
        raise InvalidInputError(f"unknown models {unknown}; known: {sorted(specs)} (see `scout models list`)")
    return [specs[n] for n in names]


def model_rows(specs: list[ModelSpec], added: bool = False) -> list[dict]:
    """models rows; a recipe model's row records the recipe's path and content hash (``added``: registered with
    `scout models add`, so later commands load it from the warehouse)."""
    rows = []
    for s in specs:
        source = model_source(s.name)
        recipe = ({"path": source.recipe, "sha256": source.sha256, "added": added}
                  if source is not None and source.recipe else None)
        rows.append(ModelRow(model=s.name, model_version=s.version, kind=s.kind.value, inputs=list(s.inputs),
                             declared_costs=s.declared_costs, resources=s.resources, recipe=recipe).to_row())
    return rows


def source_json(spec: ModelSpec) -> dict:
    source = model_source(spec.name)
    if source is None:
        raise InvalidInputError(f"model {spec.name!r} was registered from a lambda or closure, which a model "
                                f"process on a worker cannot rebuild; register a module-level factory")
    return source.to_json()
