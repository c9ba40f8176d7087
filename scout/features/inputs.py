"""What an image's features can be computed from (rgb, mask, depth, elevation), and the robot-side inputs read
from files: the object mask and the depth map a caller may pass beside its image."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scout.features.image_file import open_image

FEATURE_INPUTS = ("rgb", "mask", "depth", "elevation")
HOW_TO_GIVE = {"mask": "--mask FILE (PNG, object pixels > 127) or an RGBA image whose alpha is the mask",
               "depth": "--depth FILE (16-bit PNG in millimetres, or .npy in metres)",
               "elevation": "--elevation DEG (camera elevation above the support plane)"}


def parse_inputs(text: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """'rgb,mask' as the inputs in canonical order; rgb is required, unknown names are refused."""
    names = [n.strip() for n in text.split(",")] if isinstance(text, str) else list(text)
    names = [n for n in names if n]
    unknown = sorted(set(names) - set(FEATURE_INPUTS))
    if unknown or "rgb" not in names:
        raise InvalidInputError(f"feature inputs {names!r}: use rgb plus any of mask, depth, elevation (e.g. "
                                f"'rgb' or 'rgb,mask'){f'; unknown: {unknown}' if unknown else ''}")
    return tuple(n for n in FEATURE_INPUTS if n in names)


def given_inputs(image: np.ndarray, mask: np.ndarray | None, depth: np.ndarray | None,
                 camera_elevation: float | None) -> set[str]:
    """The inputs one call provides (an RGBA image's alpha is a mask)."""
    given = {"rgb"}
    if mask is not None or (image.ndim == 3 and image.shape[2] == 4):
        given.add("mask")
    if depth is not None:
        given.add("depth")
    if camera_elevation is not None:
        given.add("elevation")
    return given


def load_mask(path: Path | str) -> np.ndarray:
    """A mask PNG as an H x W bool array (pixels above 127 are the object; the first channel of a colour image)."""
    with open_image(path, "mask") as image:
        mask = np.asarray(image) > 127
    return mask[..., 0] if mask.ndim == 3 else mask


def load_depth(path: Path | str) -> np.ndarray:
    """A z-depth map in metres (float32, 0 = no depth) from a .npy file in metres or a 16-bit PNG in millimetres
    (the format depth cameras write)."""
    path = Path(path)
    if not path.is_file():
        raise MissingResourceError(f"no depth file at {path}")
    try:
        if path.suffix.lower() == ".npy":
            depth = np.load(path, allow_pickle=False).astype(np.float32)
        else:
            with Image.open(path) as img:
                if img.mode not in ("I;16", "I;16B", "I;16L", "I"):
                    raise InvalidInputError(f"depth image {path} is {img.mode!r}, not a 16-bit PNG in millimetres; "
                                            f"save depth as 16-bit PNG (mm) or .npy (m)")
                depth = np.asarray(img, dtype=np.float32) / 1000.0
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"cannot read the depth map {path}: {exc}") from exc
    if depth.ndim != 2 or not np.isfinite(depth).all() or (depth < 0).any():
        raise InvalidInputError(f"depth map {path} must be H x W with finite values >= 0 (got shape {depth.shape})")
    return depth
