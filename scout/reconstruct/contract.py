"""The reconstruction model contract: what a model declares, what it is given and what it returns.

Two kinds, as in the SCOUT paper: viewpoint-dependent models turn one view of the object into a mesh,
view-invariant models turn the object itself (through a simulated sensor) into a mesh. Both return a
closed triangle mesh in the world frame (z-up, support plane z = 0) or in their own frame, which
registration aligns either way.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import trimesh

from scout.errors import InvalidInputError, ScoutError
from scout.ids import check_model_name

KNOWN_INPUTS = ("rgb", "depth", "mask", "K", "cam_to_world", "mesh")


class ModelKind(str, Enum):
    VIEWPOINT_DEPENDENT = "viewpoint_dependent"
    VIEW_INVARIANT = "view_invariant"


class ReconstructionError(ScoutError):
    """A model's own recorded failure (e.g. "SfM registered 3/24 images"); the run becomes a failed row."""


class ModelTimeoutError(ReconstructionError):
    """A model (an external command) ran past its own time limit and was killed; the run becomes a timeout row."""


@dataclass(frozen=True)
class ModelSpec:
    """What a model is (name, version, kind), what it reads and what it declares it costs."""

    name: str
    version: str
    kind: ModelKind
    inputs: tuple[str, ...]
    declared_costs: dict[str, float]
    resources: dict[str, float] = field(default_factory=dict)
    timeout_s: float = 120.0
    description: str = ""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.inputs) - set(KNOWN_INPUTS))
        if unknown:
            raise InvalidInputError(f"model {self.name!r} declares unknown inputs {unknown}; "
                                    f"use a subset of {list(KNOWN_INPUTS)}")
        if not self.name or not self.version:
            raise InvalidInputError(f"model spec needs a non-empty name and version (got {self.name!r}, "
                                    f"{self.version!r})")
        check_model_name(self.name)
        if self.timeout_s <= 0:
            raise InvalidInputError(f"model {self.name!r}: timeout_s must be positive, got {self.timeout_s}")

    def __hash__(self) -> int:  # dict fields are unhashable; name + version identify a spec
        return hash((self.name, self.version))


@dataclass
class ViewInput:
    """One view handed to a viewpoint-dependent model.

    ``cam_to_world`` uses OpenCV axes (x right, y down, z forward); the world is z-up with the support
    plane at z = 0. ``depth`` is z-depth in metres (0 = background); ``mask`` is a boolean object mask.
    """

    rgb: np.ndarray
    K: np.ndarray
    cam_to_world: np.ndarray
    depth: np.ndarray | None = None
    mask: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.rgb = np.asarray(self.rgb)
        self.K = np.asarray(self.K, dtype=float)
        self.cam_to_world = np.asarray(self.cam_to_world, dtype=float)
        if self.rgb.ndim != 3 or self.rgb.shape[2] not in (3, 4):
            raise InvalidInputError(f"ViewInput.rgb must be HxWx3 (or 4), got shape {self.rgb.shape}")
        if self.K.shape != (3, 3) or self.cam_to_world.shape != (4, 4):
            raise InvalidInputError(f"ViewInput needs K 3x3 and cam_to_world 4x4, got {self.K.shape} and "
                                    f"{self.cam_to_world.shape}")
        hw = self.rgb.shape[:2]
        if self.depth is not None:
            self.depth = np.asarray(self.depth, dtype=np.float32)
            if self.depth.shape != hw:
                raise InvalidInputError(f"ViewInput.depth shape {self.depth.shape} differs from rgb {hw}")
        if self.mask is not None:
            self.mask = np.asarray(self.mask).astype(bool)
            if self.mask.shape != hw:
                raise InvalidInputError(f"ViewInput.mask shape {self.mask.shape} differs from rgb {hw}")

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    def require(self, model: str, *names: str) -> None:
        """Raise if an optional input that ``model`` needs (depth, mask) is missing."""
        missing = [n for n in names if getattr(self, n) is None]
        if missing:
            raise InvalidInputError(f"model {model!r} needs {missing} in its ViewInput; render the view "
                                    f"with them or pick a model that does not")

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays (for .npz transport to an isolated child); absent inputs are left out."""
        arrays = {"rgb": self.rgb, "K": self.K, "cam_to_world": self.cam_to_world}
        if self.depth is not None:
            arrays["depth"] = self.depth
        if self.mask is not None:
            arrays["mask"] = self.mask
        return arrays

    @staticmethod
    def from_arrays(arrays: dict[str, np.ndarray]) -> "ViewInput":
        return ViewInput(rgb=arrays["rgb"], K=arrays["K"], cam_to_world=arrays["cam_to_world"],
                         depth=arrays.get("depth"), mask=arrays.get("mask"))


class ViewpointModel(ABC):
    """A model whose input is one view of the object."""

    spec: ModelSpec

    @abstractmethod
    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        """A closed mesh of the object seen in ``view`` (world coordinates, or the model's own frame)."""


class ViewInvariantModel(ABC):
    """A model whose input is the object itself, observed through a simulated sensor."""

    spec: ModelSpec

    @abstractmethod
    def reconstruct_object(self, mesh: trimesh.Trimesh, seed: int = 0) -> trimesh.Trimesh:
        """A mesh of ``mesh`` as the model's sensor and pipeline recover it."""


Model = ViewpointModel | ViewInvariantModel
