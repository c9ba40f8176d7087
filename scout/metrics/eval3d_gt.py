"""Ground-truth-referenced surrogates of Eval3D's geometric and structural consistency (REFERENCE.md §5).

Eval3D's own metrics are reference-free and need learned models (Depth Anything; Stable Zero123 +
DreamSim; see scout.metrics.eval3d_learned). These ``_gt`` variants keep Eval3D's image protocol and
aggregation but compare the reconstruction's rendered normals and silhouettes with the registered ground
truth's, rendered by the same camera. Both are in [0, 1], higher is better, 1 = identical renders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter

from scout.errors import InvalidInputError
from scout.metrics.contract import Metric, ScoringPair, Which
from scout.metrics.render_normals import camera_rays, normalized_frame_camera, raycasting_scene, render_normals


def view_normals(pair: ScoringPair, which: Which, elevation: float, azimuth: float, resolution: int,
                 fov_y_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """One mesh's (mask, normals) image, cached on the pair so geo and struct share identical views."""
    view = (round(float(elevation), 6), round(float(azimuth) % 360.0, 6), resolution, fov_y_deg)
    gt_only = which == "gt"
    scene = pair.shared(("raycasting_scene", which), lambda: raycasting_scene(pair.mesh(which)), gt_only)
    rays = pair.shared(("rays", *view), lambda: camera_rays(normalized_frame_camera(*view)), gt_only=True)
    return pair.shared(("normals", which, *view), lambda: render_normals(scene, rays, (resolution, resolution)),
                       gt_only)


def normal_angles(mask_r: np.ndarray, n_r: np.ndarray, mask_g: np.ndarray, n_g: np.ndarray) -> np.ndarray:
    """Per-pixel angle θ between the two normal images; π where only one surface is seen, 0 off both.

    The angle between unit vectors is rotation invariant, so world-frame normals give exactly the
    camera-frame angles Eval3D computes (no per-view rotation needed).
    """
    theta = np.zeros(mask_r.shape)
    both = mask_r & mask_g
    theta[both] = np.arccos(np.clip(np.sum(n_r[both] * n_g[both], axis=1), -1.0, 1.0))
    theta[mask_r ^ mask_g] = np.pi
    return theta


def fault_fraction(theta: np.ndarray, union: np.ndarray, filter_size: int, threshold: float) -> float:
    """Eval3D's per-view fault fraction: box-filter θ, re-mask, count pixels ≥ threshold over the foreground."""
    foreground = int(np.count_nonzero(union))
    if foreground == 0:
        return 0.0
    smoothed = uniform_filter(theta * union, size=filter_size) * union
    return int(np.count_nonzero(smoothed >= threshold)) / foreground


def smoothed_normals(normals: np.ndarray, size: int) -> np.ndarray:
    """Unit normals box-averaged over ``size``×``size`` pixels (background pixels hold 0 and add nothing)."""
    mean = uniform_filter(normals, size=(size, size, 1))
    length = np.linalg.norm(mean, axis=2, keepdims=True)
    return np.divide(mean, length, out=np.zeros_like(mean), where=length > 0)


def group_max_mean(fractions: np.ndarray, group: int) -> float:
    """Eval3D aggregation: max within groups of ``group`` consecutive views, then the mean over groups."""
    return float(np.mean(np.max(fractions.reshape(-1, group), axis=1)))


class _RenderedMetric(Metric):
    """Shared camera settings and view loading of the two rendered metrics (fields set by the subclasses)."""

    elevation: float
    resolution: int
    fov_y_deg: float
    opacity_threshold: float

    @property
    def worst_value(self) -> float:
        return 0.0

    def _views(self, pair: ScoringPair, azimuths: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        return [view_normals(pair, "recon", self.elevation, az, self.resolution, self.fov_y_deg)
                + view_normals(pair, "gt", self.elevation, az, self.resolution, self.fov_y_deg) for az in azimuths]

    def _too_empty(self, views: list[tuple[np.ndarray, ...]]) -> bool:
        """Eval3D's opacity rule: a reconstruction covering < opacity_threshold of the image scores 0."""
        return float(np.mean([mask_r.mean() for mask_r, _, _, _ in views])) < self.opacity_threshold

    def _render_params(self) -> dict:
        return {"elevation_deg": self.elevation, "resolution": self.resolution, "fov_y_deg": self.fov_y_deg,
                "camera": "orbit around origin framing the unit sphere (margin 1.1), z up",
                "normals": "open3d RaycastingScene primitive normals, turned toward the camera",
                "opacity_threshold": self.opacity_threshold, "reference": "registered ground truth (GT surrogate)"}


@dataclass(frozen=True)
class Eval3DGeoGT(_RenderedMetric):
    """GT-referenced Eval3D-geo: 1 − mean over view triples of the max fault fraction, in [0, 1].

    Per view: θ between reconstruction and GT normals on the union of silhouettes (one-silhouette pixels
    count as θ = π), 11×11 box filter, faulty where ≥ 0.3 rad; views are grouped in threes, max then mean.
    """

    n_views: int = 24
    elevation: float = 15.0
    resolution: int = 128
    fov_y_deg: float = 40.0
    filter_size: int = 11
    threshold_rad: float = 0.3
    group: int = 3
    opacity_threshold: float = 0.01
    name = "eval3d_geo_gt"
    direction = "higher"

    def __post_init__(self) -> None:
        if self.n_views % self.group:
            raise InvalidInputError(f"{self.name}: n_views={self.n_views} must be a multiple of group={self.group}")

    @property
    def params(self) -> dict:
        return {"n_views": self.n_views, "azimuths": f"360*i/{self.n_views}", "filter_size": self.filter_size,
                "threshold_rad": self.threshold_rad, "group": self.group, "aggregation": "max in group, mean",
                **self._render_params()}

    def compute(self, pair: ScoringPair) -> float:
        views = self._views(pair, 360.0 * np.arange(self.n_views) / self.n_views)
        if self._too_empty(views):
            return 0.0
        fractions = np.array([fault_fraction(normal_angles(m_r, n_r, m_g, n_g), m_r | m_g, self.filter_size,
                                             self.threshold_rad) for m_r, n_r, m_g, n_g in views])
        return 1.0 - group_max_mean(fractions, self.group)


@dataclass(frozen=True)
class Eval3DStructGT(_RenderedMetric):
    """GT-referenced Eval3D-struct at azimuths 0/90/180/270, in [0, 1]: mean over views of the silhouette IoU
    weighted by coarse normal agreement, Σ_{both seen} max(0, n̄_rec·n̄_gt) / |union| (equals mask IoU when the
    normals agree). n̄ is the normal image box-averaged over 11×11 pixels, so the score follows global
    structure (as Eval3D's DreamSim comparison of whole views does) rather than surface noise, which geo scores."""

    azimuths: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
    normal_filter_size: int = 11
    elevation: float = 15.0
    resolution: int = 128
    fov_y_deg: float = 40.0
    opacity_threshold: float = 0.01
    name = "eval3d_struct_gt"
    direction = "higher"

    @property
    def params(self) -> dict:
        return {"azimuths": list(self.azimuths),
                "per_view": "sum over both-seen pixels of max(0, nbar_rec . nbar_gt) / union pixels",
                "normal_filter_size": self.normal_filter_size,
                "aggregation": "mean over views", **self._render_params()}

    def compute(self, pair: ScoringPair) -> float:
        views = self._views(pair, np.asarray(self.azimuths))
        if self._too_empty(views):
            return 0.0
        scores = []
        for m_r, n_r, m_g, n_g in views:
            union = int(np.count_nonzero(m_r | m_g))
            both = m_r & m_g
            coarse_r, coarse_g = (smoothed_normals(n, self.normal_filter_size) for n in (n_r, n_g))
            agreement = np.clip(np.sum(coarse_r[both] * coarse_g[both], axis=1), 0.0, 1.0)
            scores.append(float(agreement.sum()) / union if union else 0.0)
        return float(np.mean(scores))
