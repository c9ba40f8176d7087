"""Extension point for Eval3D's learned, reference-free metrics (REFERENCE.md §5a/§5b).

Eval3D-geo needs Depth Anything (ViT-L); Eval3D-struct needs Stable Zero123 and DreamSim. scout never
downloads weights, so these metrics exist only when (1) the weight files are on local disk and (2) an
installed package provides a backend under the entry-point group ``scout.eval3d_backends``: a callable
``factory(weights: dict[str, Path]) -> Eval3DLearnedBackend``. The backend turns rendered RGBA views
into the three model outputs below; Eval3D's aggregation then runs as in the GT variants.
"""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from scout.errors import InvalidInputError, MissingResourceError

ENTRY_POINT_GROUP = "scout.eval3d_backends"
WEIGHTS_ENV = "SCOUT_EVAL3D_WEIGHTS"

# The files Eval3D's official pipeline loads, relative to the weights folder.
REQUIRED_WEIGHTS: dict[str, str] = {
    "depth_anything_vitl": "depth_anything_v2_vitl.pth",
    "stable_zero123": "stable_zero123.ckpt",
    "dreamsim": "dreamsim/ensemble_lora/",
}


@runtime_checkable
class Eval3DLearnedBackend(Protocol):
    """What a learned Eval3D backend provides (all on rendered RGB(A) arrays, float in [0, 1])."""

    def relative_depth(self, rgb: np.ndarray) -> np.ndarray:
        """Depth Anything: (H, W) relative depth of an (H, W, 3) render."""

    def novel_views(self, rgba: np.ndarray, azimuths_deg: list[float]) -> list[np.ndarray]:
        """Stable Zero123: views of the conditioning image's object at the given relative azimuths."""

    def perceptual_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """DreamSim distance between two RGB images (higher = less similar)."""


def locate_weights(weights_dir: str | Path | None = None) -> dict[str, Path]:
    """Paths of the learned models' weights, or MissingResourceError saying which are absent and how to add them."""
    root = Path(weights_dir or os.environ.get(WEIGHTS_ENV, ""))
    if not str(root) or not root.is_dir():
        raise MissingResourceError(
            f"learned Eval3D metrics need local weights; set {WEIGHTS_ENV} (or pass weights_dir) to a folder "
            f"holding {sorted(REQUIRED_WEIGHTS.values())}; got {str(root) or 'nothing'}. The GT-referenced "
            "surrogates eval3d_geo_gt and eval3d_struct_gt need no weights.")
    paths = {name: root / rel for name, rel in REQUIRED_WEIGHTS.items()}
    missing = [f"{name} ({path})" for name, path in paths.items() if not path.exists()]
    if missing:
        raise MissingResourceError(f"learned Eval3D weights missing under {root}: {', '.join(missing)}; copy the "
                                   "official checkpoints there (scout never downloads them)")
    return paths


def load_learned_backend(weights_dir: str | Path | None = None) -> Eval3DLearnedBackend:
    """The installed learned backend, built from local weights; MissingResourceError if either is absent."""
    weights = locate_weights(weights_dir)
    entry_points = list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))
    if not entry_points:
        raise MissingResourceError(f"weights found in {next(iter(weights.values())).parent} but no package "
                                   f"provides an entry point in group {ENTRY_POINT_GROUP!r}; install one that "
                                   "wraps Depth Anything, Stable Zero123 and DreamSim")
    backend = entry_points[0].load()(weights)
    if not isinstance(backend, Eval3DLearnedBackend):
        raise InvalidInputError(f"entry point {entry_points[0].name!r} in {ENTRY_POINT_GROUP!r} returned "
                                f"{type(backend).__name__}, not an Eval3DLearnedBackend")
    return backend
