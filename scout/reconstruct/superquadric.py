"""``superquadric``: an upright superquadric fitted to the partial cloud of one depth view.

The inside-outside function of Solina & Bajcsy (1990) is fitted by non-linear least squares over
three half-sizes, two shape exponents, yaw and the xy position. With the priors of Vezzani et al.
(2017) the solid stands on the support plane (centre height = its z half-size), may not fill the
free space the camera saw in front of the observed surface, and must project inside the silhouette.
Strong on boxes, cans and balls; weak on mugs, tools and irregular shapes.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.ndimage import distance_transform_edt, map_coordinates
from scipy.optimize import least_squares

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import backproject, camera_center, horizontal_view_direction, object_mask, project

FIT_POINTS = 300
FREE_SPACE_STEPS = (0.01, 0.03)  # probes this far (m) in front of observed points, toward the camera
FREE_SPACE_WEIGHT = 2.0
SILHOUETTE_SAMPLES = 12  # surface grid whose projection must stay inside the mask
SILHOUETTE_WEIGHT = 1.0
MAX_EVALUATIONS = 100
# below 2 every superquadric is convex, so its mesh is a convex hull; at 0.1 a box's vertical edges are
# cut by 3% of its size (registered CD-L1 20 vs 13 on a built-in cereal box), at 0.03 by 0.1%
EXPONENT_BOUNDS = (0.03, 1.9)
MESH_SAMPLES = 40


def _signed_power(base: np.ndarray, exponent: float) -> np.ndarray:
    return np.sign(base) * np.abs(base) ** exponent


def _local(points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Points in the superquadric's frame (centre at its half-height above the support plane)."""
    a1, a2, a3, _, _, yaw, x0, y0 = params
    c, s = math.cos(yaw), math.sin(yaw)
    shifted = points - np.array([x0, y0, a3])
    return np.stack([c * shifted[:, 0] + s * shifted[:, 1], -s * shifted[:, 0] + c * shifted[:, 1],
                     shifted[:, 2]], axis=1)


def inside_outside(points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Solina & Bajcsy's F: < 1 inside, 1 on the surface, > 1 outside."""
    a1, a2, a3, e1, e2 = params[:5]
    local = np.abs(_local(points, params)) + 1e-12
    xy = (local[:, 0] / a1) ** (2.0 / e2) + (local[:, 1] / a2) ** (2.0 / e2)
    return xy ** (e2 / e1) + (local[:, 2] / a3) ** (2.0 / e1)


def surface_points(params: np.ndarray, samples: int) -> np.ndarray:
    """World points on the superquadric's surface, on a (samples x samples) grid of its parameters."""
    a1, a2, a3, e1, e2, yaw, x0, y0 = params
    eta, omega = np.meshgrid(np.linspace(-math.pi / 2, math.pi / 2, samples),
                             np.linspace(-math.pi, math.pi, samples, endpoint=False))
    ce, se = _signed_power(np.cos(eta), e1), _signed_power(np.sin(eta), e1)
    local = np.stack([a1 * ce * _signed_power(np.cos(omega), e2), a2 * ce * _signed_power(np.sin(omega), e2),
                      a3 * se], axis=-1).reshape(-1, 3)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.array([x0, y0, a3])


def superquadric_mesh(params: np.ndarray) -> trimesh.Trimesh:
    """Closed mesh of an upright superquadric: the convex hull of its parametric surface."""
    # flat faces (exponents near the lower bound) give many nearly coincident samples that make qhull return
    # non-manifold edges; merging them at a micrometre keeps the hull watertight
    points = np.unique(np.round(surface_points(params, MESH_SAMPLES), 6), axis=0)
    return trimesh.convex.convex_hull(points)


class _Objective:
    """Residuals: Solina's surface term on the observed points, plus the priors: no filling of the
    free space just in front of them, and no part projecting outside the silhouette."""

    def __init__(self, view: ViewInput, points: np.ndarray) -> None:
        towards_camera = camera_center(view) - points
        towards_camera /= np.linalg.norm(towards_camera, axis=1, keepdims=True)
        self.points = points
        self.probes = np.concatenate([points + step * towards_camera for step in FREE_SPACE_STEPS])
        self.view = view
        # metres per pixel of distance outside the mask, at the object's depth
        self.outside_m = distance_transform_edt(~object_mask(view)) * (
            float(np.median(project(view, points)[1])) / view.K[0, 0])

    def __call__(self, params: np.ndarray) -> np.ndarray:
        a1, a2, a3, e1 = params[:4]
        scale = math.sqrt(a1 * a2 * a3)
        surface = scale * (inside_outside(self.points, params) ** e1 - 1.0)
        free = FREE_SPACE_WEIGHT * scale * np.clip(1.0 - inside_outside(self.probes, params) ** e1, 0.0, None)
        uv, _ = project(self.view, surface_points(params, SILHOUETTE_SAMPLES))
        outside = map_coordinates(self.outside_m, [uv[:, 1] - 0.5, uv[:, 0] - 0.5], order=1, mode="nearest")
        return np.concatenate([surface, free, SILHOUETTE_WEIGHT * outside])


class SuperquadricModel(ViewpointModel):
    spec = ModelSpec(
        name="superquadric", version="2", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.1, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="upright superquadric fitted to the partial depth cloud (Solina & Bajcsy 1990)",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=FIT_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]  # the support plane itself is no part of the object
        if len(points) < 10:
            raise ReconstructionError(f"superquadric: {len(points)} object points above the support plane")
        result = least_squares(_Objective(view, points), self._initial(points, view),
                               bounds=self._bounds(points), x_scale="jac", max_nfev=MAX_EVALUATIONS)
        if not np.all(np.isfinite(result.x)):
            raise ReconstructionError("superquadric: the fit diverged to non-finite parameters")
        return superquadric_mesh(result.x)

    @staticmethod
    def _initial(points: np.ndarray, view: ViewInput) -> np.ndarray:
        """Start from the cloud's principal xy axes, pushed back from the camera by half its depth."""
        xy = points[:, :2] - points[:, :2].mean(axis=0)
        _, vectors = np.linalg.eigh(xy.T @ xy)
        major = vectors[:, 1]
        yaw = math.atan2(major[1], major[0])
        c, s = math.cos(yaw), math.sin(yaw)
        local = xy @ np.array([[c, -s], [s, c]])
        a1, a2 = (np.ptp(local, axis=0) / 2.0).clip(min=0.005)
        a3 = max(points[:, 2].max() / 2.0, 0.005)
        centre = points[:, :2].mean(axis=0) + 0.5 * min(a1, a2) * horizontal_view_direction(view)[:2]
        return np.array([a1, a2, a3, 1.0, 1.0, yaw, centre[0], centre[1]])

    @staticmethod
    def _bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        low, high = points.min(axis=0), points.max(axis=0)
        reach = float(np.max(high - low))
        lower = [0.002, 0.002, 0.002, EXPONENT_BOUNDS[0], EXPONENT_BOUNDS[0], -2 * math.pi,
                 low[0] - reach, low[1] - reach]
        upper = [2 * reach, 2 * reach, 2 * reach, EXPONENT_BOUNDS[1], EXPONENT_BOUNDS[1], 2 * math.pi,
                 high[0] + reach, high[1] + reach]
        return np.array(lower), np.array(upper)


def models() -> list[ViewpointModel]:
    return [SuperquadricModel()]
