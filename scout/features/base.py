"""The feature-extractor contract: a fixed-dimension float32 vector per image, named and versioned."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from scout.errors import InvalidInputError
from scout.features.image_file import open_image


class Extractor(ABC):
    """``extract(rgb, mask, depth, camera_elevation)`` -> float32 vector of length ``dim``; ``consumes`` names the
    inputs it reads when given (of rgb, mask, depth, elevation)."""

    name: str
    version: str
    dim: int
    consumes: tuple[str, ...] = ("rgb",)

    def consumed(self, image: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                 camera_elevation: float | None = None) -> list[str]:
        """The inputs ``extract`` reads from one call with these arguments (what a router trained on it needs)."""
        from scout.features.inputs import FEATURE_INPUTS, given_inputs

        given = given_inputs(np.asarray(image), mask, depth, camera_elevation)
        return [name for name in FEATURE_INPUTS if name in given and name in self.consumes]

    @abstractmethod
    def extract(self, rgb: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                camera_elevation: float | None = None) -> np.ndarray:
        """Features of one image; ``camera_elevation`` in degrees above the support plane."""


def read_image(image: str | Path | np.ndarray) -> np.ndarray:
    """An H x W x 3 (or x 4 with alpha) uint8 array from a file path or an array (float images in [0, 1])."""
    if isinstance(image, (str, Path)):
        with open_image(image) as img:
            has_alpha = img.mode in ("RGBA", "LA") or (img.mode == "P" and "transparency" in img.info)
            return np.asarray(img.convert("RGBA" if has_alpha else "RGB"))
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise InvalidInputError(f"an image must be H x W x 3 (RGB) or H x W x 4 (RGBA), got shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    if np.issubdtype(arr.dtype, np.floating):
        if not np.isfinite(arr).all() or arr.min() < 0 or arr.max() > 1:
            raise InvalidInputError("a float image must have finite values in [0, 1]")
        return np.round(arr * 255).astype(np.uint8)
    raise InvalidInputError(f"images must be uint8 or float in [0, 1], got dtype {arr.dtype}")


def check_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A boolean H x W object mask matching the image."""
    mask = np.asarray(mask)
    if mask.shape != shape:
        raise InvalidInputError(f"mask shape {mask.shape} differs from the image's {shape}; pass the mask of this "
                                "image, at its size")
    return mask.astype(bool)
