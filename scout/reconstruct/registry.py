"""Models by name: the built-in CPU models, third-party models from the ``scout.models`` entry points,
and models registered at run time (tests, notebooks).

Every registered model remembers a ``module:attribute`` reference to the factory that made it, so an
isolated child process (scout.reconstruct.runner) can rebuild the same model from its name.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import logging
from collections.abc import Callable
from dataclasses import dataclass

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
    "scout.reconstruct.scanner_tsdf:models",
    "scout.reconstruct.photogrammetry:models",
]

Factory = Callable[[], "Model | list[Model] | tuple[Model, ...]"]


class DuplicateModelError(InvalidInputError):
    """Two factories registered models under the same name."""


class PluginLoadError(ScoutError):
    """A ``scout.models`` entry point or factory could not be loaded or returned something that is not a model."""


@dataclass(frozen=True)
class _Entry:
    model: Model
    source: str | None  # "module:attribute" a fresh process can import, or None (lambda, closure)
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


def _add(registry: dict[str, _Entry], factory: Factory, source: str | None, origin: str) -> list[ModelSpec]:
    models = models_from_factory(factory, origin)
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
        _add(registry, factory, reference, f"built-in {reference}")
    for entry_point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        origin = f"entry point {entry_point.name} = {entry_point.value} (group {ENTRY_POINT_GROUP})"
        try:
            factory = entry_point.load()
        except Exception as exc:
            raise PluginLoadError(f"cannot load {origin}: {type(exc).__name__}: {exc}; fix or uninstall "
                                  f"the package that declares it") from exc
        _add(registry, factory, entry_point.value, origin)
    return registry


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
    return _add(_entries(), factory, _factory_reference(factory), f"register_model({factory!r})")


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


def model_source(name: str) -> str | None:
    """The ``module:attribute`` factory reference of model ``name`` (None if it cannot be re-imported)."""
    return _check_known(name).source


def list_models() -> list[ModelSpec]:
    """Specs of every registered model, sorted by name."""
    return [entry.model.spec for _, entry in sorted(_entries().items())]
