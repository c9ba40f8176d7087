"""Reconstruction models: the contract, the registry, the isolated runner and the built-in CPU models."""

from scout.reconstruct.contract import (
    ModelKind,
    ModelSpec,
    ReconstructionError,
    ViewInput,
    ViewInvariantModel,
    ViewpointModel,
)

__all__ = ["ModelKind", "ModelSpec", "ReconstructionError", "ViewInput", "ViewInvariantModel", "ViewpointModel"]
