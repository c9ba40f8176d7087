"""Handcrafted image features: colour, gradient orientation, silhouette shape, depth and camera elevation.

No weights, fixed dimension (``DIM``), deterministic, numpy/scipy vectorised. Images are first
reduced by an integer factor to at most ``WORK_SIZE`` pixels on their long side (box filter for
colour and mask, nearest sample for depth), which keeps a 512² image at a few ms and makes the
features nearly independent of the input resolution. Blocks, in order:
- colour (15): per-channel mean, std and 10/50/90th percentiles of RGB inside the mask, in [0, 1];
- hsv (21): hue histogram (12 bins) of chromatic pixels (saturation > 0.1), saturation and value
  histograms (4 bins each), chromatic fraction;
- gradient (47): HOG-like magnitude-weighted histograms of unsigned gradient orientation (9 bins)
  over the mask in 2 x 2 cells of its bounding box and overall (each L2-normalised), edge density and
  mean gradient magnitude;
- shape (17): area fraction, extent (area / bbox area), solidity (area / convex-hull area),
  eccentricity, log bbox aspect, boundary compactness, centroid offset and bbox size relative to the
  image, 7 log-scaled Hu moments;
- depth (6): presence flag, valid fraction, median depth (m), (p90 - p10) / median, std / median,
  mean |depth gradient| / median; zeros without depth;
- elevation (3): presence flag, sin and cos of the camera elevation; zeros when unknown;
- mask (2): mask estimated from the background flag, whole-image fallback flag.

Mask policy (what a robot can provide): pass the object mask when you have one (a segmenter, or
depth above the support plane); an RGBA image's alpha channel is used next; otherwise the mask is
estimated from the background colour: the median colour of a 2-pixel border is taken as background
and pixels differing from it by more than ``BACKGROUND_TOLERANCE`` (max over channels, 0-255) are
the object, cleaned by a 3 x 3 opening. That suits the renders (uniform background) and robot
images on a plain table; if it finds less than 0.1 % or more than 98 % foreground the whole image
is used and the fallback flag is set.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from scout.errors import InvalidInputError
from scout.features.base import Extractor, check_mask, read_image

VERSION = "1"
N_HUE, N_SAT, N_VAL, N_ORIENT = 12, 4, 4, 9
BACKGROUND_TOLERANCE = 12
WORK_SIZE = 256
BLOCKS = (("colour", 15), ("hsv", N_HUE + N_SAT + N_VAL + 1), ("gradient", 5 * N_ORIENT + 2), ("shape", 17),
          ("depth", 6), ("elevation", 3), ("mask", 2))
DIM = sum(size for _, size in BLOCKS)
_EPS = 1e-12


def estimate_mask(rgb: np.ndarray, tolerance: int = BACKGROUND_TOLERANCE) -> tuple[np.ndarray, bool]:
    """(mask, usable) from the background colour of the image border (see the module docstring)."""
    border = np.concatenate([rgb[:2].reshape(-1, 3), rgb[-2:].reshape(-1, 3),
                             rgb[:, :2].reshape(-1, 3), rgb[:, -2:].reshape(-1, 3)])
    background = np.median(border, axis=0).astype(np.uint8)
    distance = np.zeros(rgb.shape[:2], np.uint8)
    for c in range(3):  # per channel in uint8: |a - b| without widening, ~10x faster than a max over axis 2
        channel = rgb[:, :, c]
        np.maximum(distance, np.maximum(channel, background[c]) - np.minimum(channel, background[c]), out=distance)
    differs = (distance > tolerance).view(np.uint8)
    # 3 x 3 binary opening (outside = background) as separable min/max filters, cheaper than binary_opening
    opened = ndimage.maximum_filter(ndimage.minimum_filter(differs, 3, mode="constant"), 3, mode="constant")
    mask = opened.astype(bool)
    fraction = float(mask.mean())
    return mask, 0.001 < fraction < 0.98


def _colour(values: np.ndarray) -> np.ndarray:
    """Mean, std and percentiles per channel from exact uint8 histograms (faster than np.percentile)."""
    m = len(values)
    hist = np.bincount((values.astype(np.int32) + np.array([0, 256, 512])).ravel(), minlength=768).reshape(3, 256)
    levels = np.arange(256, dtype=np.float64)
    mean = hist @ levels / m
    std = np.sqrt(np.maximum(hist @ levels ** 2 / m - mean ** 2, 0.0))
    cumulative = np.cumsum(hist, axis=1)
    pct = np.stack([[np.searchsorted(cumulative[c], q * m) for q in (0.1, 0.5, 0.9)] for c in range(3)])
    return np.concatenate([mean, std, pct.T.ravel()]) / 255.0


def _hsv(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    hsv = np.asarray(Image.fromarray(np.ascontiguousarray(rgb)).convert("HSV"))[mask]
    h, s, v = (hsv[:, i].astype(np.int32) for i in range(3))
    chromatic = s > 25
    hue = np.bincount(h[chromatic] * N_HUE // 256, minlength=N_HUE) / max(int(chromatic.sum()), 1)
    sat = np.bincount(s * N_SAT // 256, minlength=N_SAT) / len(s)
    val = np.bincount(v * N_VAL // 256, minlength=N_VAL) / len(v)
    return np.concatenate([hue, sat, val, [chromatic.mean()]])


def _gradient(gray: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Orientation histograms over the mask (2 x 2 cells of its bbox, then all), edge density, mean magnitude."""
    gx = np.zeros_like(gray)
    gy = np.zeros_like(gray)
    gx[:, 1:-1] = gray[:, 2:] - gray[:, :-2]
    gy[1:-1, :] = gray[2:, :] - gray[:-2, :]
    ys, xs = np.nonzero(mask)
    gx, gy = gx[ys, xs], gy[ys, xs]
    mag = np.hypot(gx, gy)
    bins = np.minimum((np.mod(np.arctan2(gy, gx), np.pi) * (N_ORIENT / np.pi)).astype(np.int64), N_ORIENT - 1)
    cell = (ys >= (ys.min() + ys.max()) / 2) * 2 + (xs >= (xs.min() + xs.max()) / 2)
    hist = np.bincount(cell * N_ORIENT + bins, weights=mag, minlength=4 * N_ORIENT).reshape(4, N_ORIENT)
    hist = np.vstack([hist, hist.sum(axis=0)])
    hist = hist / (np.linalg.norm(hist, axis=1, keepdims=True) + _EPS)
    return np.concatenate([hist.ravel(), [(mag > 20.0).mean(), mag.mean() / 255.0]])


def _hu(eta: dict[tuple[int, int], float]) -> np.ndarray:
    """The 7 Hu invariants from normalised central moments, log-scaled as -sign(h) log10|h| / 10."""
    n20, n02, n11 = eta[2, 0], eta[0, 2], eta[1, 1]
    n30, n03, n21, n12 = eta[3, 0], eta[0, 3], eta[2, 1], eta[1, 2]
    a, b = n30 + n12, n21 + n03
    hu = np.array([
        n20 + n02,
        (n20 - n02) ** 2 + 4 * n11 ** 2,
        (n30 - 3 * n12) ** 2 + (3 * n21 - n03) ** 2,
        a ** 2 + b ** 2,
        (n30 - 3 * n12) * a * (a ** 2 - 3 * b ** 2) + (3 * n21 - n03) * b * (3 * a ** 2 - b ** 2),
        (n20 - n02) * (a ** 2 - b ** 2) + 4 * n11 * a * b,
        (3 * n21 - n03) * a * (a ** 2 - 3 * b ** 2) - (n30 - 3 * n12) * b * (3 * a ** 2 - b ** 2),
    ])
    return -np.sign(hu) * np.log10(np.maximum(np.abs(hu), 1e-30)) / 10.0


def _solidity(crop: np.ndarray, area: float) -> float:
    """Area over the convex hull of the pixel squares (hull of each row's extreme pixel corners)."""
    rows = np.flatnonzero(crop.any(axis=1))
    left = crop[rows].argmax(axis=1)
    right = crop.shape[1] - 1 - crop[rows, ::-1].argmax(axis=1)
    ys = np.concatenate([rows - 0.5, rows + 0.5, rows - 0.5, rows + 0.5])
    xs = np.concatenate([left - 0.5, left - 0.5, right + 0.5, right + 0.5])
    try:
        hull_area = ConvexHull(np.column_stack([xs, ys])).volume  # a 2-D hull's "volume" is its area
    except QhullError:
        return 1.0
    return float(min(area / hull_area, 1.0))


def _shape(mask: np.ndarray) -> np.ndarray:
    H, W = mask.shape
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    crop = mask[y0:y1, x0:x1]
    fcrop = crop.astype(np.float64)
    area = float(fcrop.sum())
    y = np.arange(y0, y1, dtype=np.float64)
    x = np.arange(x0, x1, dtype=np.float64)
    cy, cx = (fcrop.sum(axis=1) @ y) / area, (fcrop.sum(axis=0) @ x) / area
    powers = np.arange(4)
    # central moments mu_pq = sum (x - cx)^p (y - cy)^q as one small matrix product over the crop
    mu = ((y - cy)[:, None] ** powers).T @ fcrop @ ((x - cx)[:, None] ** powers)  # mu[q, p]
    eta = {(p, q): mu[q, p] / area ** (1 + (p + q) / 2) for p in range(4) for q in range(4) if 2 <= p + q <= 3}
    cov = np.array([[mu[0, 2], mu[1, 1]], [mu[1, 1], mu[2, 0]]]) / area
    lam = np.linalg.eigvalsh(cov)
    eccentricity = math.sqrt(max(0.0, 1.0 - lam[0] / lam[1])) if lam[1] > _EPS else 0.0
    padded = np.pad(crop, 1)
    interior = (padded[1:-1, 1:-1] & padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:])
    boundary = area - float(interior.sum())
    bh, bw = float(y1 - y0), float(x1 - x0)
    return np.concatenate([[
        area / (H * W), area / (bh * bw), _solidity(crop, area), eccentricity, math.log(bw / bh),
        boundary / (2.0 * math.sqrt(math.pi * area)), cx / W - 0.5, cy / H - 0.5, bw / W, bh / H,
    ], _hu(eta)])


def _depth(depth: np.ndarray | None, mask: np.ndarray) -> np.ndarray:
    if depth is None:
        return np.zeros(6)
    valid = mask & np.isfinite(depth) & (depth > 0)
    if not valid.any():
        return np.array([1.0, 0, 0, 0, 0, 0])
    values = depth[valid].astype(np.float64)
    p10, median, p90 = np.percentile(values, [10, 50, 90])
    filled = np.where(valid, depth, median)
    both_x, both_y = valid[:, 1:] & valid[:, :-1], valid[1:] & valid[:-1]
    steps = np.concatenate([np.abs(np.diff(filled, axis=1))[both_x], np.abs(np.diff(filled, axis=0))[both_y]])
    grad = float(steps.mean()) if len(steps) else 0.0
    return np.array([1.0, valid.sum() / mask.sum(), median, (p90 - p10) / median, values.std() / median,
                     grad / median])


def _elevation(camera_elevation: float | None) -> np.ndarray:
    if camera_elevation is None:
        return np.zeros(3)
    rad = math.radians(float(camera_elevation))
    return np.array([1.0, math.sin(rad), math.cos(rad)])


class HandcraftedExtractor(Extractor):
    """The default extractor: no weights, ``DIM`` features (see the module docstring for the layout)."""

    name = "handcrafted"
    version = VERSION
    dim = DIM
    consumes = ("rgb", "mask", "depth", "elevation")

    def extract(self, rgb: np.ndarray, mask: np.ndarray | None = None, depth: np.ndarray | None = None,
                camera_elevation: float | None = None) -> np.ndarray:
        image = read_image(rgb)
        shape = image.shape[:2]
        if min(shape) < 3:
            raise InvalidInputError(f"image of shape {image.shape} is too small for handcrafted features (min 3 x 3)")
        if mask is None and image.shape[2] == 4:
            mask = image[:, :, 3] > 127
        if depth is not None:
            depth = np.asarray(depth, dtype=np.float32)
            if depth.shape != shape:
                raise InvalidInputError(f"depth shape {depth.shape} differs from the image's {shape}")
        rgb3, obj, depth = _work_resolution(image[:, :, :3], None if mask is None else check_mask(mask, shape), depth)
        estimated, fallback = 0.0, 0.0
        if obj is None:
            obj, usable = estimate_mask(rgb3)
            estimated = 1.0
            if not usable:
                obj, fallback = np.ones(rgb3.shape[:2], bool), 1.0
        if obj.sum() < 4:
            obj, fallback = np.ones(rgb3.shape[:2], bool), 1.0
        rows, cols = np.flatnonzero(obj.any(axis=1)), np.flatnonzero(obj.any(axis=0))
        box = (slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2))  # bbox + 1 px
        rgb_box, obj_box = rgb3[box], obj[box]
        gray = rgb_box @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
        features = np.concatenate([
            _colour(rgb_box[obj_box]), _hsv(rgb_box, obj_box), _gradient(gray, obj_box), _shape(obj),
            _depth(None if depth is None else depth[box], obj_box), _elevation(camera_elevation),
            [estimated, fallback],
        ]).astype(np.float32)
        if features.shape != (DIM,):
            raise AssertionError(f"handcrafted layout broken: {features.shape} != ({DIM},)")
        return features


def _work_resolution(rgb: np.ndarray, mask: np.ndarray | None, depth: np.ndarray | None
                     ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Reduce by the smallest integer factor that brings the long side to <= WORK_SIZE."""
    factor = -(-max(rgb.shape[:2]) // WORK_SIZE)
    if factor <= 1:
        return np.ascontiguousarray(rgb), mask, depth
    h, w = rgb.shape[0] // factor * factor, rgb.shape[1] // factor * factor  # whole blocks only
    small = np.asarray(Image.fromarray(np.ascontiguousarray(rgb[:h, :w])).reduce(factor))  # box filter, in C
    if mask is not None:
        mask = np.asarray(Image.fromarray(mask[:h, :w].astype(np.uint8) * 255).reduce(factor)) > 127
    if depth is not None:
        depth = np.ascontiguousarray(depth[factor // 2:h:factor, factor // 2:w:factor])
    return small, mask, depth
