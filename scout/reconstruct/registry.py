"""Models by name: the built-in CPU models, third-party models from the ``scout.models`` entry points, external
models from recipe files (``$SCOUT_MODEL_RECIPES``, or those a warehouse registered with ``scout models add``),
and models registered at run time (tests, notebooks).

Every registered model remembers its source (a ``module:attribute`` factory reference, or a recipe path and its
content hash), so a planned cell can carry it and a model process on any worker rebuilds the same model from it
(``build_model``) without the registry or the warehouse.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scout.errors import InvalidInputError, ScoutError
from scout.reconstruct.contract import Model, ModelSpec, ViewInvariantModel, ViewpointModel

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "scout.models"

# Factories of the built-in models as "module:callable" strings, imported lazily: each callable returns
# a model or a list of models. To add built-ins, append a line here. A module that is not there yet is
# skipped with a warning, so one missing module does not take the others down.
_BUILTIN_FACTORIES: list[str] = [
    "scout.reconstruct.lathe:models",
    "scout.reconstruct.support_extrude:models",
    "scout.reconstruct.mirror_complete:models",
    "scout.reconstruct.superquadric:models",
    "scout.reconstruct.convex_hull:models",
    "scout.reconstruct.inflate:models",
    "scout.reconstruct.scanner_tsdf:models",
    "scout.reconstruct.photogrammetry:models",
]

Factory = Callable[[], "Model | list[Model] | tuple[Model, ...]"]


class DuplicateModelError(InvalidInputError):
    """Two factories registered models under the same name."""


class PluginLoadError(ScoutError):
    """A ``scout.models`` entry point or factory could not be loaded or returned something that is not a model."""


class ModelSourceError(ScoutError):
    """A model's source cannot be used here: its factory does not import, or its recipe moved or changed."""


@dataclass(frozen=True)
class ModelSource:
    """Where a model comes from: an importable factory, or a recipe file with the sha256 of its content."""

    factory: str | None = None
    recipe: str | None = None
    sha256: str | None = None

    def to_json(self) -> dict[str, str]:
        return {k: v for k, v in (("factory", self.factory), ("recipe", self.recipe), ("sha256", self.sha256)) if v}

    @staticmethod
    def from_json(data: dict[str, Any]) -> "ModelSource":
        source = ModelSource(data.get("factory"), data.get("recipe"), data.get("sha256"))
        if bool(source.factory) == bool(source.recipe) or (source.recipe and not source.sha256):
            raise ModelSourceError(f"a model source names a factory or a recipe with its sha256, got {data!r}")
        return source


@dataclass(frozen=True)
class _Entry:
    model: Model
    source: ModelSource | None  # None: a lambda or closure no other process can rebuild
    origin: str  # where it came from, for error messages


_registry: dict[str, _Entry] | None = None


def load_factory(reference: str) -> Factory:
    """Import the callable a ``module:attribute`` reference names."""
    module_name, _, attribute = reference.partition(":")
    if not module_name or not attribute:
        raise PluginLoadError(f"factory reference {reference!r} is not of the form 'module:attribute'")
    target: object = importlib.import_module(module_name)
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise PluginLoadError(f"factory {reference!r}: {module_name} has no attribute {attribute!r}")
        target = getattr(target, part)
    if not callable(target):
        raise PluginLoadError(f"factory {reference!r} is a {type(target).__name__}, not a callable")
    return target  # type: ignore[return-value]


def models_from_factory(factory: Factory, origin: str) -> list[Model]:
    """Call ``factory`` and check that it made one or more models with specs."""
    try:
        made = factory()
    except ScoutError:
        raise
    except Exception as exc:
        raise PluginLoadError(f"model factory {origin} raised {type(exc).__name__}: {exc}") from exc
    models = list(made) if isinstance(made, (list, tuple)) else [made]
    for model in models:
        if not isinstance(model, (ViewpointModel, ViewInvariantModel)):
            raise PluginLoadError(f"model factory {origin} returned a {type(model).__name__}; return "
                                  f"ViewpointModel or ViewInvariantModel instances")
        if not isinstance(getattr(model, "spec", None), ModelSpec):
            raise PluginLoadError(f"model {type(model).__name__} from {origin} has no ModelSpec 'spec'")
    return models


def _factory_reference(factory: Factory) -> str | None:
    """The importable ``module:qualname`` of a module-level function or class, else None."""
    module, qualname = getattr(factory, "__module__", None), getattr(factory, "__qualname__", None)
    if not module or not qualname or "<" in qualname or module == "__main__":
        return None
    return f"{module}:{qualname}"


def _add(registry: dict[str, _Entry], factory: Factory, source: ModelSource | None, origin: str) -> list[ModelSpec]:
    return _add_models(registry, models_from_factory(factory, origin), source, origin)


def _add_models(registry: dict[str, _Entry], models: list[Model], source: ModelSource | None,
                origin: str) -> list[ModelSpec]:
    for model in models:
        name = model.spec.name
        if name in registry:
            raise DuplicateModelError(f"model name {name!r} from {origin} is already registered by "
                                      f"{registry[name].origin}; rename one of them")
    for model in models:
        registry[model.spec.name] = _Entry(model, source, origin)
    return [m.spec for m in models]


def _load_registry() -> dict[str, _Entry]:
    registry: dict[str, _Entry] = {}
    for reference in _BUILTIN_FACTORIES:
        module_name = reference.partition(":")[0]
        try:
            factory = load_factory(reference)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            log.warning("built-in model module %s is not installed; its models are unavailable", module_name)
            continue
        _add(registry, factory, ModelSource(factory=reference), f"built-in {reference}")
    for entry_point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        origin = f"entry point {entry_point.name} = {entry_point.value} (group {ENTRY_POINT_GROUP})"
        try:
            factory = entry_point.load()
        except Exception as exc:
            raise PluginLoadError(f"cannot load {origin}: {type(exc).__name__}: {exc}; fix or uninstall "
                                  f"the package that declares it") from exc
        _add(registry, factory, ModelSource(factory=entry_point.value), origin)
    from scout.reconstruct.external import RECIPES_ENV, recipe_env_paths

    for path in recipe_env_paths():
        _add_recipe(registry, path, None, f"recipe {path} (from ${RECIPES_ENV})")
    return registry


def _add_recipe(registry: dict[str, _Entry], path: Path, sha256: str | None, origin: str) -> ModelSpec:
    from scout.reconstruct.external import ExternalModel, load_recipe

    recipe = load_recipe(path, sha256)
    source = ModelSource(recipe=str(Path(path).resolve()), sha256=recipe.sha256)
    known = registry.get(recipe.name)
    if known is not None and known.source == source:
        return known.model.spec
    return _add_models(registry, [ExternalModel(recipe)], source, origin)[0]


def _entries() -> dict[str, _Entry]:
    global _registry
    if _registry is None:
        _registry = _load_registry()
    return _registry


def reload_registry() -> None:
    """Forget every model; the next lookup loads built-ins and entry points again (e.g. after a pip install)."""
    global _registry
    _registry = None


def register_model(factory: Factory) -> list[ModelSpec]:
    """Register the model(s) a factory makes; a module-level factory can also run in isolated children."""
    reference = _factory_reference(factory)
    return _add(_entries(), factory, ModelSource(factory=reference) if reference else None,
                f"register_model({factory!r})")


def register_recipe(path: str | Path, sha256: str | None = None, origin: str | None = None) -> ModelSpec:
    """Register the external model of a recipe file (again: a no-op); with ``sha256``, the file's content must
    still have that hash (RecipeChangedError otherwise)."""
    return _add_recipe(_entries(), Path(path), sha256, origin or f"recipe {path}")


def unregister_model(name: str) -> None:
    """Remove one model by name (tests that registered their own)."""
    _check_known(name)
    del _entries()[name]


def _check_known(name: str) -> _Entry:
    entries = _entries()
    if name not in entries:
        raise InvalidInputError(f"unknown model {name!r}; known models: {sorted(entries)}")
    return entries[name]


def get_model(name: str) -> Model:
    """The registered model called ``name``."""
    return _check_known(name).model


def model_source(name: str) -> ModelSource | None:
    """Where model ``name`` comes from (None if no other process can rebuild it: a lambda or closure)."""
    return _check_known(name).source


def model_origin(name: str) -> str:
    """Where model ``name`` was registered from, in words (built-in, entry point, recipe file)."""
    return _check_known(name).origin


def build_model(name: str, source: ModelSource) -> Model:
    """Model ``name`` rebuilt from its source in this process (an isolated model process on any worker)."""
    if source.recipe:
        from scout.reconstruct.external import ExternalModel, RecipeError, load_recipe

        try:
            models: list[Model] = [ExternalModel(load_recipe(source.recipe, source.sha256))]
        except RecipeError as exc:
            raise ModelSourceError(f"model {name!r}: {exc}") from exc
        origin = f"recipe {source.recipe}"
    else:
        try:
            factory = load_factory(str(source.factory))
        except (ImportError, PluginLoadError) as exc:
            raise ModelSourceError(f"model {name!r}: cannot import its factory {source.factory} here "
                                   f"({type(exc).__name__}: {exc}); install the package that provides it on "
                                   f"every worker") from exc
        models, origin = models_from_factory(factory, source.factory), f"factory {source.factory}"
    for model in models:
        if model.spec.name == name:
            return model
    raise ModelSourceError(f"{origin} made no model named {name!r} (it made {[m.spec.name for m in models]})")


def list_models() -> list[ModelSpec]:
    """Specs of every registered model, sorted by name."""
    return [entry.model.spec for _, entry in sorted(_entries().items())]
