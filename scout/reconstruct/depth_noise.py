"""A seeded structured-light depth noise model, so simulated scans err the way real sensors do.

A structured-light sensor triangulates depth from the disparity ``d = f·b / z`` between a projected
pattern and the camera (f: focal length in pixels, b: projector-camera baseline in metres). Following
Khoshelham & Elberink (2012, "Accuracy and resolution of Kinect depth data"), an error of σ_d pixels
in disparity becomes an axial depth error

    σ_z(z) = z² · σ_d / (f · b),

so the error grows with the square of the depth, and the sensor reports disparities in steps of
``disparity_step_px`` (Kinect: 1/8 px), which quantises depth in steps that also grow with z². Following
Nguyen, Izadi & Lovell (2012, "Modeling Kinect sensor noise for improved 3D reconstruction"), the axial
error grows steeply as the surface turns away from the sensor, by the factor θ²/(π/2 − θ)² of the angle
θ between the viewing ray and the surface normal. Pixels are lost where the pattern cannot be decoded:
at grazing angles (probability ramping from 0 at ``grazing_start_deg`` to 1 at ``grazing_full_deg``),
along depth discontinuities (projector shadow and mixed pixels), and at random (``dropout_rate``).
Dropped pixels read 0, scout's "no depth" value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from scout.errors import InvalidInputError


@dataclass(frozen=True)
class StructuredLightNoise:
    """Parameters of the sensor model (defaults: a close-range desktop structured-light scanner)."""

    baseline_m: float = 0.075  # projector-camera baseline (Kinect v1: 7.5 cm)
    disparity_sigma_px: float = 0.08  # σ_d, disparity noise in pixels (Kinect v1 ~0.1 px at 640 px width)
    disparity_step_px: float = 0.125  # disparity quantisation step (Kinect v1 reports 1/8 px)
    angle_gain: float = 0.05  # weight of Nguyen's θ²/(π/2 − θ)² term on σ_z
    grazing_start_deg: float = 70.0  # incidence angle where dropout starts
    grazing_full_deg: float = 85.0  # incidence angle where every pixel is lost
    edge_jump_rel: float = 0.03  # neighbour depth jump, relative to depth, that marks a discontinuity
    edge_width_px: int = 1  # pixels lost on each side of a discontinuity
    edge_dropout: float = 0.9  # probability a pixel on a discontinuity band is lost
    dropout_rate: float = 0.005  # random dropout anywhere on the surface

    def __post_init__(self) -> None:
        if self.baseline_m <= 0 or self.disparity_sigma_px < 0 or self.disparity_step_px < 0:
            raise InvalidInputError(f"structured-light noise needs baseline_m > 0 and non-negative disparity "
                                    f"sigma/step, got {self}")
        if not 0 < self.grazing_start_deg < self.grazing_full_deg <= 90:
            raise InvalidInputError(f"need 0 < grazing_start_deg < grazing_full_deg <= 90, got "
                                    f"{self.grazing_start_deg}, {self.grazing_full_deg}")
        for name in ("edge_dropout", "dropout_rate"):
            if not 0 <= getattr(self, name) <= 1:
                raise InvalidInputError(f"{name} is a probability in [0, 1], got {getattr(self, name)}")


def backproject(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """HxWx3 camera-frame points (OpenCV axes) of a z-depth map; pixel (row, col) is the ray through its centre."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=float) + 0.5, np.arange(h, dtype=float) + 0.5)
    x = (u - K[0, 2]) / K[0, 0] * depth
    y = (v - K[1, 2]) / K[1, 1] * depth
    return np.stack([x, y, depth], axis=-1)


def incidence_angles(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Angle (radians) between each pixel's viewing ray and the surface normal estimated from the depth map."""
    points = backproject(depth, K)
    d_row = np.gradient(points, axis=0)
    d_col = np.gradient(points, axis=1)
    normals = np.cross(d_col, d_row)
    norm_n = np.linalg.norm(normals, axis=-1)
    norm_r = np.linalg.norm(points, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs(np.sum(normals * points, axis=-1)) / (norm_n * norm_r)
    cos = np.where(np.isfinite(cos), np.clip(cos, 0.0, 1.0), 0.0)
    return np.arccos(cos)


def depth_discontinuities(depth: np.ndarray, jump_rel: float) -> np.ndarray:
    """Pixels whose 4-neighbourhood holds a depth jump above ``jump_rel``·z, or the object's silhouette."""
    valid = depth > 0
    padded = np.pad(depth, 1, mode="edge")
    centre = padded[1:-1, 1:-1]
    jumps = np.zeros(depth.shape, dtype=bool)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        neighbour = padded[dy:dy + depth.shape[0], dx:dx + depth.shape[1]]
        jumps |= (neighbour <= 0) | (np.abs(neighbour - centre) > jump_rel * centre)
    return jumps & valid


def axial_sigma(depth: np.ndarray, angle: np.ndarray, focal_px: float, noise: StructuredLightNoise) -> np.ndarray:
    """Per-pixel σ_z in metres: the disparity-error term z²σ_d/(f·b) times Nguyen's angle factor."""
    base = depth ** 2 * noise.disparity_sigma_px / (focal_px * noise.baseline_m)
    theta = np.minimum(angle, np.radians(89.0))  # the factor diverges at 90°; those pixels drop out anyway
    return base * (1.0 + noise.angle_gain * theta ** 2 / (np.pi / 2 - theta) ** 2)


def quantize_depth(depth: np.ndarray, focal_px: float, noise: StructuredLightNoise) -> np.ndarray:
    """Round each depth to the nearest reportable disparity step (0 stays 0)."""
    if noise.disparity_step_px == 0:
        return depth
    fb = focal_px * noise.baseline_m
    out = np.zeros_like(depth)
    valid = depth > 0
    disparity = np.maximum(np.round(fb / depth[valid] / noise.disparity_step_px), 1.0) * noise.disparity_step_px
    out[valid] = fb / disparity
    return out


def apply_structured_light_noise(depth: np.ndarray, K: np.ndarray, seed: int | tuple[int, ...],
                                 noise: StructuredLightNoise = StructuredLightNoise()) -> np.ndarray:
    """A noisy copy of a clean z-depth map (metres, 0 = none) as the structured-light sensor would report it.

    ``seed`` is an int or a tuple of ints (e.g. (scan seed, view index)) for numpy's default_rng.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise InvalidInputError(f"depth map must be HxW, got shape {depth.shape}")
    rng = np.random.default_rng(seed)
    focal_px = float(K[0, 0] + K[1, 1]) / 2.0
    valid = depth > 0
    angle = incidence_angles(depth, K)
    noisy = depth + rng.standard_normal(depth.shape) * axial_sigma(depth, angle, focal_px, noise)
    noisy = quantize_depth(np.where(valid, np.maximum(noisy, 1e-6), 0.0), focal_px, noise)

    ramp = (np.degrees(angle) - noise.grazing_start_deg) / (noise.grazing_full_deg - noise.grazing_start_deg)
    drop_p = np.clip(ramp, 0.0, 1.0)
    edges = depth_discontinuities(depth, noise.edge_jump_rel)
    if noise.edge_width_px > 1:
        edges = ndimage.binary_dilation(edges, iterations=noise.edge_width_px - 1) & valid
    drop_p = np.where(edges, np.maximum(drop_p, noise.edge_dropout), drop_p)
    drop_p = np.maximum(drop_p, noise.dropout_rate)
    dropped = rng.random(depth.shape) < drop_p
    return np.where(valid & ~dropped, noisy, 0.0).astype(np.float32)
