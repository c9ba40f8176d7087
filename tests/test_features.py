"""Feature extractors: handcrafted (deterministic, fixed dim, flags, mask policy) and local-weights backbones."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image
from safetensors.torch import save_file
from torch import nn

from scout.errors import InvalidInputError, MissingResourceError
from scout.features import get_extractor
from scout.features.backbone import WEIGHTS_ENV, BackboneSpec, register_backbone
from scout.features.handcrafted import BLOCKS, DIM, estimate_mask
from scout.features.registry import UnknownExtractorError


def block(features: np.ndarray, name: str) -> np.ndarray:
    start = 0
    for block_name, size in BLOCKS:
        if block_name == name:
            return features[start:start + size]
        start += size
    raise KeyError(name)


def object_image(size: int = 128, colour=(200, 60, 40), radius: float = 0.3, seed: int = 0):
    """A textured ellipse on a uniform light background, its mask and a depth map."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size] / size
    mask = ((yy - 0.5) / radius) ** 2 + ((xx - 0.55) / (0.7 * radius)) ** 2 < 1
    image = np.full((size, size, 3), 235, np.uint8)
    texture = rng.integers(-30, 30, size=(int(mask.sum()), 3))
    image[mask] = np.clip(np.array(colour) + texture, 0, 255).astype(np.uint8)
    depth = np.where(mask, 0.6 + 0.1 * yy, 0.0).astype(np.float32)
    return image, mask, depth


def test_handcrafted_is_deterministic_with_fixed_dim():
    extractor = get_extractor("handcrafted")
    image, mask, depth = object_image()
    a = extractor.extract(image, mask=mask, depth=depth, camera_elevation=45.0)
    b = extractor.extract(image.copy(), mask=mask.copy(), depth=depth.copy(), camera_elevation=45.0)
    assert a.dtype == np.float32 and a.shape == (DIM,) == (extractor.dim,)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all()
    other = extractor.extract(object_image(colour=(40, 90, 200), radius=0.2)[0])
    assert other.shape == (DIM,) and not np.allclose(a, other)
    big = extractor.extract(object_image(size=512)[0])
    assert big.shape == (DIM,)


def test_handcrafted_flags_for_depth_elevation_and_mask():
    extractor = get_extractor("handcrafted")
    image, mask, depth = object_image()
    plain = extractor.extract(image, mask=mask)
    assert block(plain, "depth").tolist() == [0.0] * 6
    assert block(plain, "elevation").tolist() == [0.0] * 3
    assert block(plain, "mask").tolist() == [0.0, 0.0]
    rich = extractor.extract(image, mask=mask, depth=depth, camera_elevation=90.0)
    d = block(rich, "depth")
    assert d[0] == 1.0 and d[1] == pytest.approx(1.0) and d[2] == pytest.approx(0.65, abs=0.02)
    np.testing.assert_allclose(block(rich, "elevation"), [1.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_array_equal(block(rich, "colour"), block(plain, "colour"))
    estimated = extractor.extract(image)
    assert block(estimated, "mask").tolist() == [1.0, 0.0]
    shape_given, shape_estimated = block(plain, "shape"), block(estimated, "shape")
    assert shape_estimated[0] == pytest.approx(shape_given[0], rel=0.05)  # area fraction


def test_background_mask_estimate_and_fallback():
    image, mask, _ = object_image()
    estimated, usable = estimate_mask(image)
    assert usable and (estimated == mask).mean() > 0.98
    noise = np.random.default_rng(0).integers(0, 255, size=(64, 64, 3), dtype=np.uint8)
    _, usable = estimate_mask(noise)
    assert not usable
    features = get_extractor("handcrafted").extract(noise)
    assert block(features, "mask").tolist() == [1.0, 1.0]


def test_alpha_channel_and_image_files(tmp_path):
    extractor = get_extractor("handcrafted")
    image, mask, _ = object_image()
    rgba = np.dstack([image, np.where(mask, 255, 0).astype(np.uint8)])
    from_alpha = extractor.extract(rgba)
    np.testing.assert_array_equal(from_alpha, extractor.extract(image, mask=mask))
    Image.fromarray(rgba).save(tmp_path / "view.png")
    np.testing.assert_array_equal(extractor.extract(tmp_path / "view.png"), from_alpha)
    np.testing.assert_array_equal(extractor.extract(image.astype(np.float32) / 255.0, mask=mask),
                                  extractor.extract(image, mask=mask))


def test_handcrafted_rejects_bad_inputs(tmp_path):
    extractor = get_extractor("handcrafted")
    image, mask, depth = object_image()
    with pytest.raises(InvalidInputError, match="H x W x 3"):
        extractor.extract(image[:, :, 0])
    with pytest.raises(InvalidInputError, match="mask shape"):
        extractor.extract(image, mask=mask[:10])
    with pytest.raises(InvalidInputError, match="depth shape"):
        extractor.extract(image, depth=depth[:10])
    with pytest.raises(MissingResourceError, match="does not exist"):
        extractor.extract(tmp_path / "missing.png")
    with pytest.raises(UnknownExtractorError, match="handcrafted"):
        get_extractor("sift")


class TinyConvNetForTests(nn.Module):
    """A locally constructed stand-in for a pretrained backbone (no real weights exist offline)."""

    def __init__(self) -> None:
        super().__init__()
        self.conv = nn.Conv2d(3, 6, kernel_size=3, stride=2)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.head = nn.Linear(6, 10)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.pool(torch.relu(self.conv(x))).flatten(1))


def _cut_head(model: nn.Module) -> nn.Module:
    model.head = nn.Identity()
    return model


SPEC = register_backbone(BackboneSpec("tiny-conv-for-tests", TinyConvNetForTests, "tiny_conv_for_tests", 6,
                                      features=_cut_head, input_size=32), replace=True)


def _save_weights(folder, suffix=".safetensors"):
    torch.manual_seed(0)
    state = TinyConvNetForTests().state_dict()
    if suffix == ".safetensors":
        save_file(state, str(folder / "tiny_conv_for_tests.safetensors"))
    else:
        torch.save(state, folder / f"tiny_conv_for_tests{suffix}")
    return state


def test_backbone_refuses_missing_weights_with_a_clear_message(tmp_path, monkeypatch):
    monkeypatch.setenv(WEIGHTS_ENV, str(tmp_path))
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    with pytest.raises(MissingResourceError) as err:
        get_extractor("backbone:tiny-conv-for-tests")
    message = str(err.value)
    assert "tiny_conv_for_tests.safetensors" in message and WEIGHTS_ENV in message and str(tmp_path) in message
    assert "never downloads" in message
    with pytest.raises(MissingResourceError, match="resnet50.safetensors"):
        get_extractor("backbone:resnet50", weights_dir=tmp_path)
    with pytest.raises(UnknownExtractorError, match="registered"):
        get_extractor("backbone:dinov2")


@pytest.mark.parametrize("suffix", [".safetensors", ".pth"])
def test_backbone_runs_a_locally_constructed_model(tmp_path, suffix):
    state = _save_weights(tmp_path, suffix)
    extractor = get_extractor("backbone:tiny-conv-for-tests", weights_dir=tmp_path)
    image, mask, _ = object_image(size=64)
    features = extractor.extract(image, mask=mask)
    assert features.shape == (6,) == (extractor.dim,) and features.dtype == np.float32
    np.testing.assert_array_equal(features, extractor.extract(image, mask=mask))
    model = TinyConvNetForTests()
    model.load_state_dict(state)
    with torch.no_grad():
        expected = _cut_head(model).eval()(extractor.preprocess(image, mask)).reshape(-1).numpy()
    np.testing.assert_allclose(features, expected, rtol=1e-6)
    assert extractor.name == "backbone:tiny-conv-for-tests" and extractor.version.startswith("1-")
    both = get_extractor("backbone:tiny-conv-for-tests+tiny-conv-for-tests", weights_dir=tmp_path)
    assert both.dim == 12
    np.testing.assert_array_equal(both.extract(image, mask=mask), np.concatenate([features, features]))


def test_backbone_rejects_weights_of_another_architecture(tmp_path):
    save_file({"conv.weight": torch.zeros(2, 2)}, str(tmp_path / "tiny_conv_for_tests.safetensors"))
    with pytest.raises(InvalidInputError, match="does not fit"):
        get_extractor("backbone:tiny-conv-for-tests", weights_dir=tmp_path)
