"""An extractor that reads only some of its inputs, e.g. ``handcrafted[rgb]``: features for a router that must
route on what the robot can give it (an RGB camera without depth, or no segmenter)."""

from __future__ import annotations

import numpy as np

from scout.features.base import Extractor, read_image
from scout.features.inputs import FEATURE_INPUTS


def restricted_name(base: str, inputs: tuple[str, ...]) -> str:
    return f"{base}[{','.join(inputs)}]"


def split_restriction(name: str) -> tuple[str, str | None]:
    """('handcrafted', 'rgb,mask') for 'handcrafted[rgb,mask]'; (name, None) without brackets."""
    if name.endswith("]") and "[" in name:
        base, _, inputs = name[:-1].partition("[")
        return base, inputs
    return name, None


class RestrictedExtractor(Extractor):
    """``base`` given only ``inputs``: the others are dropped before it sees them (an image's alpha too, unless
    the mask is allowed), so training and routing compute the same features from the same inputs."""

    def __init__(self, base: Extractor, inputs: tuple[str, ...]) -> None:
        self.base = base
        self.inputs = tuple(i for i in FEATURE_INPUTS if i in inputs)
        self.name = restricted_name(base.name, self.inputs)
        self.version = base.version
        self.dim = base.dim
        self.consumes = tuple(i for i in base.consumes if i in self.inputs)

    def extract(self, rgb: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                camera_elevation: float | None = None) -> np.ndarray:
        image = read_image(rgb)
        if "mask" not in self.inputs:
            image, mask = image[:, :, :3], None
        return self.base.extract(image, mask=mask, depth=depth if "depth" in self.inputs else None,
                                 camera_elevation=camera_elevation if "elevation" in self.inputs else None)
