"""Feature extractors by name: ``handcrafted`` or ``backbone:<name>[+<name>...]``, either restricted to some inputs
with a suffix such as ``[rgb]`` or ``[rgb,mask]`` (scout.features.restricted)."""

from __future__ import annotations

from pathlib import Path

from scout.errors import InvalidInputError
from scout.features.base import Extractor
from scout.features.handcrafted import HandcraftedExtractor
from scout.features.inputs import parse_inputs
from scout.features.restricted import RestrictedExtractor, split_restriction


class UnknownExtractorError(InvalidInputError):
    """No feature extractor is known under the requested name."""


def get_extractor(name: str, weights_dir: str | Path | None = None) -> Extractor:
    """The extractor called ``name``; backbones load their weights from local files only (see backbone.py)."""
    base_name, inputs = split_restriction(name)
    if inputs is not None:
        base = get_extractor(base_name, weights_dir)
        allowed = parse_inputs(inputs)
        if set(base.consumes) <= set(allowed):
            return base  # the restriction drops nothing this extractor reads
        return RestrictedExtractor(base, allowed)
    if name == HandcraftedExtractor.name:
        return HandcraftedExtractor()
    from scout.features.backbone import BACKBONES, BackboneExtractor, ConcatExtractor  # lazy: torch for backbones only
    if name.startswith("backbone:"):
        names = name.split(":", 1)[1].split("+")
        unknown = [n for n in names if n not in BACKBONES]
        if unknown or not all(names):
            raise UnknownExtractorError(f"unknown backbones {unknown or names} in {name!r}; registered: "
                                        f"{sorted(BACKBONES)} (add others with register_backbone)")
        parts: list[Extractor] = [BackboneExtractor(BACKBONES[n], weights_dir) for n in names]
        return parts[0] if len(parts) == 1 else ConcatExtractor(parts)
    raise UnknownExtractorError(f"unknown feature extractor {name!r}; use 'handcrafted' or 'backbone:<name>' with "
                                f"<name> in {sorted(BACKBONES)}")
