"""Robot-side inputs read from files: the object mask a caller may pass beside its image."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scout.features.image_file import open_image


def load_mask(path: Path | str) -> np.ndarray:
    """A mask PNG as an H x W bool array (pixels above 127 are the object; the first channel of a colour image)."""
    with open_image(path, "mask") as image:
        mask = np.asarray(image) > 127
    return mask[..., 0] if mask.ndim == 3 else mask
