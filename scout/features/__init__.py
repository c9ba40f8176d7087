"""Image features for routing: handcrafted statistics (default, no weights) and pretrained backbones."""

from scout.features.base import Extractor
from scout.features.registry import get_extractor

__all__ = ["Extractor", "get_extractor"]
