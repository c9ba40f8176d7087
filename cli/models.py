"""`scout models list|add|remove`, `scout metrics list` and `scout reconstruct-one`: the model pool and the metrics."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import pyarrow as pa
import typer

from cli.context import console, warehouse
from cli.options import Format, OutputFormat
from cli.output import print_listing

app = typer.Typer()
models_app = typer.Typer(help="The reconstruction model pool.", no_args_is_help=True)
metrics_app = typer.Typer(help="The scoring metrics.", no_args_is_help=True)
app.add_typer(models_app, name="models")
app.add_typer(metrics_app, name="metrics")


def _measured_costs() -> dict[str, tuple]:
    """Measured medians per model, or none before the warehouse exists (the pool lists without one)."""
    from warehouse.connect import WarehouseError
    from warehouse.lookups import measured_model_costs

    try:
        return measured_model_costs(warehouse(read_only=True))
    except WarehouseError:
        return {}


@models_app.command("list")
def models_list(format: Format = OutputFormat.table) -> None:
    """The model pool: kind, version, declared costs, (when run) measured median costs, and where each model comes
    from (built-in, entry point, recipe file)."""
    from flows.pool import model_pool
    from scout.reconstruct.registry import model_origin
    from warehouse.connect import WarehouseError

    measured = _measured_costs()
    try:
        pool, _ = model_pool(warehouse(read_only=True))
    except WarehouseError:  # no warehouse yet: the pool the code and $SCOUT_MODEL_RECIPES define
        pool, _ = model_pool(None)
    rows = []
    for spec in pool:
        wall, mem, runs, failures = measured.get(spec.name, (None, None, 0, 0))
        rows.append({"model": spec.name, "kind": spec.kind.value, "version": spec.version,
                     "declared costs": ", ".join(f"{k}={v:g}" for k, v in spec.declared_costs.items()),
                     "median wall s": wall, "median peak MB": mem, "runs": runs, "failed": failures,
                     "source": model_origin(spec.name)})
    print_listing(pa.Table.from_pylist(rows), format, "models",
                  {"median wall s": "{:.3f}".format, "median peak MB": "{:.0f}".format})


@models_app.command("add")
def models_add(name: Optional[str] = typer.Argument(None, help="A model taken out with `scout models remove`."),
               recipe: Optional[Path] = typer.Option(None, "--recipe",
                                                     help="An external-model recipe (deploy/models/*.toml).")) -> None:
    """Put a model in the pool of every later command and process: an external model from a recipe (the warehouse
    keeps its path and content hash; an edited recipe added again is a new version), or a removed model back."""
    from flows.pool import model_rows
    from scout.errors import InvalidInputError
    from scout.reconstruct.registry import model_source, register_recipe
    from warehouse.pool import restore_model, stored_versions

    if (name is None) == (recipe is None):
        raise InvalidInputError("name a removed model (`scout models add NAME`) or a recipe (`scout models add "
                                "--recipe FILE`), not both or neither")
    wh = warehouse()
    if recipe is None:
        _check_in_code_or_warehouse(wh, name)
        back = restore_model(wh, name)
        console.print(f"model {name} is back in the pool" if back else f"model {name} is already in the pool")
        return
    spec = register_recipe(recipe.resolve())
    known = dict(stored_versions(wh, spec.name))
    wh.insert("models", model_rows([spec], added=True), on_conflict="update")
    restore_model(wh, spec.name)
    if spec.version in known:
        console.print(f"model {spec.name} version {spec.version} from {recipe} is already registered "
                      f"({known[spec.version]} reconstructions stored)")
    else:
        older = f"; earlier versions {sorted(known)} keep their rows" if known else ""
        console.print(f"model {spec.name} version {spec.version} registered from {recipe} (content sha256 "
                      f"{model_source(spec.name).sha256[:12]}...): every later command runs it{older}")


def _check_in_code_or_warehouse(wh, name: str) -> None:
    from scout.errors import InvalidInputError
    from warehouse.pool import removed_models, stored_versions

    if name not in removed_models(wh) and not stored_versions(wh, name):
        from scout.reconstruct.registry import get_model

        try:
            get_model(name)
        except InvalidInputError:
            raise InvalidInputError(f"unknown model {name!r}: nothing to put back; add an external model with "
                                    f"`scout models add --recipe FILE`") from None


@models_app.command("remove")
def models_remove(name: str = typer.Argument(..., help="The model to take out of the pool.")) -> None:
    """Take a model out of the pool: later runs neither compute nor train on it; its stored reconstructions and
    scores stay (queryable in the tables), and `scout models add NAME` puts it back."""
    from flows.pool import model_pool
    from scout.errors import InvalidInputError
    from warehouse.pool import remove_model, removed_models, stored_versions

    wh = warehouse()
    if name in removed_models(wh):
        console.print(f"model {name} is already out of the pool")
        return
    pool, _ = model_pool(wh)
    if name not in {s.name for s in pool} and not stored_versions(wh, name):
        raise InvalidInputError(f"unknown model {name!r}; the pool is {sorted(s.name for s in pool)}")
    remove_model(wh, name)
    kept = sum(n for _, n in stored_versions(wh, name))
    console.print(f"model {name} is out of the pool; its {kept} stored reconstructions stay in the warehouse "
                  f"(`scout models add {name}` puts it back)")


@metrics_app.command("list")
def metrics_list(format: Format = OutputFormat.table) -> None:
    """The metrics with direction, version, worst value and parameters; opt-in ones (the grasp metrics) are
    computed only when `scout score --metrics` names them."""
    from scout.metrics.registry import list_metrics

    rows = [{"metric": m.name, "direction": m.direction, "version": m.version, "worst": float(m.worst_value),
             "opt-in": bool(m.opt_in), "params": json.dumps(m.params, default=str)}
            for m in list_metrics(include_opt_in=True)]
    print_listing(pa.Table.from_pylist(rows), format, "metrics", {"worst": "{:g}".format})


@app.command("reconstruct-one")
def reconstruct_one(model: str = typer.Option(..., help="Registered model name."),
                    image: Path = typer.Option(..., help="RGB PNG."),
                    camera: Path = typer.Option(..., help="Camera JSON (K, cam_to_world)."),
                    out: Path = typer.Option(..., help="Mesh to write."),
                    depth: Optional[Path] = typer.Option(None, help="Depth .npy (metres)."),
                    mask: Optional[Path] = typer.Option(None, help="Mask PNG."),
                    seed: int = typer.Option(0, help="Seed.")) -> None:
    """Reconstruct one view with one built-in model (what the external adapter calls)."""
    from scout.reconstruct.one_shot import main as one_shot

    argv = ["--model", model, "--image", str(image), "--camera", str(camera), "--out", str(out), "--seed", str(seed)]
    argv += ["--depth", str(depth)] if depth else []
    argv += ["--mask", str(mask)] if mask else []
    raise typer.Exit(one_shot(argv))
