"""Pretrained-backbone features (paper §4.1 used CLIP ViT-B/32, ResNet-50, ViT-B/16 and ConvNeXt-B).

A backbone is a BackboneSpec: a builder of the torch architecture, how to cut it to its feature
output, the weights file stem and the preprocessing. Weights are read only from local files, never
downloaded: ``weights_dir`` (argument), else ``$SCOUT_WEIGHTS_DIR``, else torch's own hub cache
(``$TORCH_HOME/hub/checkpoints``, default ``~/.cache/torch/hub/checkpoints``); files named
``<stem>.safetensors``, ``<stem>.pth``/``.pt`` or torchvision's ``<stem>-<hash>.pth``. Safetensors load
with ``safetensors.torch``, .pth/.pt with ``torch.load(weights_only=True)`` (no pickled code).

The torchvision architectures (resnet50, vit_b_16, convnext_base) need torchvision, which is an
optional extra (it does not import beside torch 2.13; see STACK.md). CLIP needs its own package and
is not registered here; register any nn.Module with ``register_backbone``. Preprocessing: with a mask
(or alpha) the object is composited on white, then the image is resized to ``input_size`` square
(bicubic) and normalised with the spec's mean and std. The extractor version includes the first 12
hex digits of the weights file's sha256, so different weights never share stored features.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from safetensors.torch import load_file
from torch import nn

from scout.errors import InvalidInputError, MissingResourceError
from scout.features.base import Extractor, check_mask, read_image
from scout.ids import file_sha256

WEIGHTS_ENV = "SCOUT_WEIGHTS_DIR"
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _identity(module: nn.Module) -> nn.Module:
    return module


@dataclass(frozen=True)
class BackboneSpec:
    """How to build, load and run one backbone."""

    name: str
    build: Callable[[], nn.Module]  # the full architecture the weights file was saved from
    weights_stem: str
    dim: int
    features: Callable[[nn.Module], nn.Module] = field(default=_identity)  # cut the loaded model to its features
    input_size: int = 224
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD
    version: str = "1"


BACKBONES: dict[str, BackboneSpec] = {}


def register_backbone(spec: BackboneSpec, replace: bool = False) -> BackboneSpec:
    """Make ``spec`` available as ``backbone:<spec.name>``."""
    if spec.name in BACKBONES and not replace:
        raise InvalidInputError(f"backbone {spec.name!r} is already registered; pass replace=True to override it")
    if "+" in spec.name or ":" in spec.name:
        raise InvalidInputError(f"backbone name {spec.name!r} may not contain '+' or ':'")
    BACKBONES[spec.name] = spec
    return spec


def _search_dirs(weights_dir: str | Path | None) -> list[Path]:
    if weights_dir is not None:
        return [Path(weights_dir)]
    dirs = [Path(os.environ[WEIGHTS_ENV])] if os.environ.get(WEIGHTS_ENV) else []
    torch_home = Path(os.environ.get("TORCH_HOME", Path.home() / ".cache" / "torch"))
    return dirs + [torch_home / "hub" / "checkpoints"]


def weights_path(spec: BackboneSpec, weights_dir: str | Path | None = None) -> Path:
    """The local weights file of ``spec``, or MissingResourceError saying where to put it."""
    dirs = _search_dirs(weights_dir)
    for directory in dirs:
        for suffix in (".safetensors", ".pth", ".pt"):
            if (directory / f"{spec.weights_stem}{suffix}").is_file():
                return directory / f"{spec.weights_stem}{suffix}"
        hub_named = sorted(directory.glob(f"{spec.weights_stem}-*.pth")) if directory.is_dir() else []
        if hub_named:
            return hub_named[0]
    raise MissingResourceError(
        f"backbone {spec.name!r} needs its weights file {spec.weights_stem}.safetensors (or .pth/.pt, or "
        f"torchvision's {spec.weights_stem}-<hash>.pth) in one of {[str(d) for d in dirs]}; scout never downloads "
        f"weights: copy the file there, or set {WEIGHTS_ENV} to the folder that holds it")


def load_state_dict_file(path: Path) -> dict[str, torch.Tensor]:
    """A state dict from .safetensors or a weights-only torch file (``{"state_dict": ...}`` wrappers unwrapped)."""
    if path.suffix == ".safetensors":
        return load_file(str(path))
    state = torch.load(str(path), map_location="cpu", weights_only=True)
    for key in ("state_dict", "model"):
        if isinstance(state, dict) and isinstance(state.get(key), dict):
            state = state[key]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise InvalidInputError(f"{path} does not hold a state dict of tensors")
    return state


class BackboneExtractor(Extractor):
    """Features of one registered backbone, loaded from local weights."""

    consumes = ("rgb", "mask")  # the mask composites the object on white; depth and elevation are not read

    def __init__(self, spec: BackboneSpec, weights_dir: str | Path | None = None) -> None:
        path = weights_path(spec, weights_dir)
        model = spec.build()
        try:
            model.load_state_dict(load_state_dict_file(path), strict=True)
        except RuntimeError as exc:
            raise InvalidInputError(f"weights file {path} does not fit backbone {spec.name!r}: {exc}") from exc
        self.spec = spec
        self.module = spec.features(model).eval()
        self.name = f"backbone:{spec.name}"
        self.version = f"{spec.version}-{file_sha256(str(path))[:12]}"
        self.dim = spec.dim
        self.weights_file = path
        self._mean = torch.tensor(spec.mean, dtype=torch.float32).view(1, 3, 1, 1)
        self._std = torch.tensor(spec.std, dtype=torch.float32).view(1, 3, 1, 1)

    def preprocess(self, rgb: np.ndarray, mask: np.ndarray | None = None) -> torch.Tensor:
        """1 x 3 x S x S normalised tensor (object composited on white when a mask or alpha is given)."""
        image = read_image(rgb)
        if mask is None and image.shape[2] == 4:
            mask = image[:, :, 3] > 127
        pixels = image[:, :, :3]
        if mask is not None:
            pixels = np.where(check_mask(mask, pixels.shape[:2])[:, :, None], pixels, np.uint8(255))
        size = self.spec.input_size
        resized = Image.fromarray(np.ascontiguousarray(pixels)).resize((size, size), Image.Resampling.BICUBIC)
        tensor = torch.from_numpy(np.asarray(resized, dtype=np.float32) / 255.0).permute(2, 0, 1).unsqueeze(0)
        return (tensor - self._mean) / self._std

    @torch.inference_mode()
    def extract(self, rgb: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                camera_elevation: float | None = None) -> np.ndarray:
        features = self.module(self.preprocess(rgb, mask)).reshape(-1).numpy().astype(np.float32)
        if features.shape != (self.dim,):
            raise InvalidInputError(f"backbone {self.spec.name!r} produced {features.shape[0]} features, its spec "
                                    f"declares {self.dim}")
        return features


class ConcatExtractor(Extractor):
    """Several extractors side by side (the paper concatenated four backbones)."""

    consumes = ("rgb", "mask")

    def __init__(self, parts: list[Extractor]) -> None:
        self.parts = parts
        self.name = "backbone:" + "+".join(p.name.split(":", 1)[1] for p in parts)
        self.version = "+".join(p.version for p in parts)
        self.dim = sum(p.dim for p in parts)

    def extract(self, rgb: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                camera_elevation: float | None = None) -> np.ndarray:
        return np.concatenate([p.extract(rgb, mask, depth, camera_elevation) for p in self.parts])


def _torchvision(arch: str) -> Callable[[], nn.Module]:
    def build() -> nn.Module:
        try:
            import torchvision.models as models
        except ImportError as exc:
            raise MissingResourceError(
                f"backbone {arch!r} needs torchvision, which is not installed (it cannot import beside torch 2.13; "
                "the working pair is torch==2.14.1 + torchvision==0.29.1, see STACK.md)") from exc
        return getattr(models, arch)(weights=None)
    return build


def _drop_attribute(attr: str) -> Callable[[nn.Module], nn.Module]:
    def cut(model: nn.Module) -> nn.Module:
        setattr(model, attr, nn.Identity())
        return model
    return cut


def _drop_last_classifier(model: nn.Module) -> nn.Module:
    model.classifier[-1] = nn.Identity()
    return model


for _spec in (
    BackboneSpec("resnet50", _torchvision("resnet50"), "resnet50", 2048, _drop_attribute("fc")),
    BackboneSpec("vit_b_16", _torchvision("vit_b_16"), "vit_b_16", 768, _drop_attribute("heads")),
    BackboneSpec("convnext_base", _torchvision("convnext_base"), "convnext_base", 1024, _drop_last_classifier),
):
    register_backbone(_spec)
