"""``lathe``: a surface of revolution about a vertical (gravity) axis, fitted to one depth view and its silhouette.

Every normal line of a surface of revolution meets its axis (Pottmann & Randrup 1998, rotational surface
fitting to range data), so the axis is the robust least-squares meeting point of the observed normals'
horizontal lines. About that axis the solid's cross-section in the (distance d, height z) half-plane is
{d <= r(z)} and {z <= h(d)}: r(z) is the farthest observed point at each height (the side the view
sees), h(d) the highest observed point at each distance (lids, rims, a cup's or bowl's inside). Below
the lowest height the view sees, the side continues along the circle or line that fits the lowest
seen flank (a ball's underside, a cup's taper); between seen heights it is interpolated; everywhere r is
capped by the silhouette's visual hull about the axis. Strong on cans, cups, bowls, bottles and balls;
weak on boxes, tools and handles (they are revolved too).
"""

from __future__ import annotations

import math

import contourpy
import numpy as np
import trimesh
from scipy.ndimage import binary_fill_holes, median_filter

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import backproject, object_mask

CLOUD_POINTS = 20_000  # observed points for the profile
NORMAL_POINTS = 4_000  # of them, with estimated normals, for the axis
NORMAL_NEIGHBOURS = 20
AXIS_ITERATIONS = 8  # reweighted least-squares passes (Tukey's biweight)
HEIGHT_BINS = 128  # slices of the profile r(z)
RADIUS_BINS = 64  # rings of the top envelope h(d)
MIN_PIECE_SHARE = 0.05  # pieces of the cross-section smaller than this share of the largest are dropped
MIN_BIN_POINTS = 3  # a slice with fewer observed points counts as unseen
MIN_FLANK_SLICES = 4  # seen slices a flank needs before it is continued
FLANK_SHARE = 0.25  # a straight flank continues along the line of its lowest quarter
ARC_MIN_DROP = 0.1  # a bulge's flank falls inward by at least this share of its height
ARC_MAX_MISFIT = 0.15  # and fits its arc within this share of that fall (YCB balls, fruit 0.02-0.14; cups 0.3+)
FLANK_MIN_SPAN = 0.1  # share of the object's height a flank spans before it is continued (a lid's dish is none)
ANGLES = 24  # points tested on each slice's circle against the silhouette
HULL_BISECTIONS = 12  # radius resolution of the visual hull: max_radius / 2**HULL_BISECTIONS
SECTIONS = 48  # facets around the output solid


class _Silhouette:
    """The hole-filled mask and the camera, to test where a circle about the axis projects."""

    def __init__(self, view: ViewInput) -> None:
        self.view = view
        self.mask = binary_fill_holes(object_mask(view)).astype(np.float32)
        self.world_to_cam = np.linalg.inv(view.cam_to_world)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether world points (..., 3) project in front of the camera inside the silhouette.

        Inside means the bilinearly interpolated mask (pixel centres at +0.5) is at least 1/2 there: that
        contour runs between the inner and outer pixel centres, where the true outline most likely is.
        """
        cam = points @ self.world_to_cam[:3, :3].T + self.world_to_cam[:3, 3]
        z = cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = cam[..., 0] / z * self.view.K[0, 0] + self.view.K[0, 2] - 0.5
            y = cam[..., 1] / z * self.view.K[1, 1] + self.view.K[1, 2] - 0.5
        ok = (z > 1e-6) & (x >= 0) & (x < self.view.width - 1) & (y >= 0) & (y < self.view.height - 1)
        x, y = x[ok], y[ok]
        u, v = x.astype(np.int64), y.astype(np.int64)
        fu, fv = x - u, y - v
        m = self.mask
        level = ((1 - fv) * ((1 - fu) * m[v, u] + fu * m[v, u + 1])
                 + fv * ((1 - fu) * m[v + 1, u] + fu * m[v + 1, u + 1]))
        result = np.zeros(points.shape[:-1], dtype=bool)
        result[ok] = level >= 0.5
        return result

    def hull_profile(self, axis: np.ndarray, heights: np.ndarray, max_radius: float) -> np.ndarray:
        """Per height, the largest circle about the axis that projects inside the silhouette; no bound (inf)
        where the axis itself projects outside it (an object that is no solid of revolution: a banana's
        normals meet beside it), so the observed points alone shape the profile there.

        The mask is hole-filled, so a circle inside it means the whole disc is inside, and concentric
        circles are nested: the fit is monotone in the radius and bisection finds it.
        """
        angles = np.linspace(0.0, 2.0 * math.pi, ANGLES, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        centres = np.concatenate([np.broadcast_to(axis, (len(heights), 2)), heights[:, None]], axis=1)
        low, high = np.zeros(len(heights)), np.full(len(heights), max_radius)
        for _ in range(HULL_BISECTIONS):
            mid = 0.5 * (low + high)
            points = np.repeat(centres[:, None, :], ANGLES, axis=1)
            points[..., :2] += mid[:, None, None] * ring
            fits = self.inside(points).all(axis=1)
            low, high = np.where(fits, mid, low), np.where(fits, high, mid)
        return np.where(self.inside(centres), low, np.inf)


def revolution_axis(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """xy of the vertical axis that the horizontal normal lines meet best (Tukey-reweighted least squares).

    A normal's line is weighted by its horizontal share squared: a lid's vertical normals say nothing
    about the axis. Raises ReconstructionError when the lines are all parallel (no axis is fixed).
    """
    horizontal = normals[:, :2]
    weight0 = np.einsum("ij,ij->i", horizontal, horizontal)
    direction = horizontal / np.sqrt(np.maximum(weight0, 1e-12))[:, None]
    across = np.stack([-direction[:, 1], direction[:, 0]], axis=1)  # unit normal of each line in the plane
    offsets = np.einsum("ij,ij->i", across, points[:, :2])
    weight = weight0
    axis = points[:, :2].mean(axis=0)
    for _ in range(AXIS_ITERATIONS):
        A = np.einsum("i,ij,ik->jk", weight, across, across)
        if np.linalg.eigvalsh(A)[0] < 1e-3 * max(float(np.trace(A)), 1e-12):
            raise ReconstructionError("lathe: the observed normals are all parallel; no vertical axis fits them")
        axis = np.linalg.solve(A, across.T @ (weight * offsets))
        residual = np.abs(across @ axis - offsets)
        scale = 4.685 * 1.4826 * float(np.median(residual[weight0 > 0.25])) if np.any(weight0 > 0.25) else 0.0
        weight = weight0 * np.clip(1.0 - (residual / max(scale, 1e-5)) ** 2, 0.0, None) ** 2
    return axis


def side_profile(d: np.ndarray, z: np.ndarray, heights: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """r(z): the farthest observed point per slice, interpolated between seen slices, continued below the
    lowest one (the hidden underside, see _underside), and capped by the visual hull."""
    step = heights[1] - heights[0]
    slices = np.clip(np.round(z / step).astype(int), 0, len(heights) - 1)
    farthest = np.full(len(heights), -1.0)
    np.maximum.at(farthest, slices, d)
    seen = np.nonzero(np.bincount(slices, minlength=len(heights)) >= MIN_BIN_POINTS)[0]
    if len(seen) < 2:
        raise ReconstructionError(f"lathe: the view sees the object at {len(seen)} heights; too few for a profile")
    seen_radius = median_filter(farthest[seen], size=3, mode="nearest")
    radius = np.interp(np.arange(len(heights)), seen, seen_radius)
    below = np.arange(len(heights)) < seen[0]
    if below.any():
        radius[below] = _underside(heights[seen], seen_radius, heights[below])
    return np.clip(np.minimum(radius, hull), 0.0, None)


def _underside(z_seen: np.ndarray, r_seen: np.ndarray, z_below: np.ndarray) -> np.ndarray:
    """The side below the lowest seen slice. A bulge (the seen side narrows from its widest slice, below it
    or, when nothing below is seen, above it) continues along the arc with a vertical tangent there: a
    ball's or a fruit's underside. Else a seen flank below the widest slice continues along its lowest
    quarter's line (a cup's taper); else the side drops straight from the widest slice (seen from above)."""
    widest = int(np.argmax(r_seen))
    z_w, r_w = float(z_seen[widest]), float(r_seen[widest])
    min_span = FLANK_MIN_SPAN * float(z_seen[-1])

    def long_enough(part: np.ndarray) -> bool:
        return len(part) >= MIN_FLANK_SLICES and float(np.ptp(z_seen[part])) >= min_span

    lower = np.nonzero(z_seen < z_w)[0]
    flank = lower if long_enough(lower) else np.nonzero(z_seen > z_w)[0]
    if long_enough(flank):
        rho = _bulge_arc(z_seen[flank] - z_w, r_w - r_seen[flank])
        if rho is not None:
            reach = np.sqrt(np.clip(rho ** 2 - (z_below - z_w) ** 2, 0.0, None))
            return np.where(z_below >= z_w - rho, r_w - rho + reach, 0.0)
    if long_enough(lower):
        z, r = z_seen[lower], r_seen[lower]
        quarter = max(MIN_FLANK_SLICES, int(np.searchsorted(z, z[0] + FLANK_SHARE * (z_w - z[0]), side="right")))
        slope, intercept = np.polyfit(z[:quarter], r[:quarter], 1)
        return np.clip(slope * z_below + intercept, 0.0, r_w)
    return np.full(len(z_below), r_w)


def _bulge_arc(dz: np.ndarray, drop: np.ndarray) -> float | None:
    """Radius of the arc r = r_w - rho + sqrt(rho^2 - dz^2) (vertical tangent at the widest slice) that best
    fits the flank's drop from the widest radius, or None when the flank is no such arc (a straight wall,
    a rim, a bottle's shoulder)."""
    span, fall = float(np.abs(dz).max()), float(drop.max())
    if fall < ARC_MIN_DROP * span:
        return None
    rhos = np.geomspace(span, 20.0 * span, 60)
    fits = rhos[:, None] - np.sqrt(np.clip(rhos[:, None] ** 2 - dz[None, :] ** 2, 0.0, None))
    misfit = np.sqrt(np.mean((fits - drop[None, :]) ** 2, axis=1))
    best = int(np.argmin(misfit))
    return float(rhos[best]) if misfit[best] <= ARC_MAX_MISFIT * fall else None


def top_profile(d: np.ndarray, z: np.ndarray, max_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Ring centres and h(d): the highest observed point per ring; a ring with no point takes its nearest
    seen neighbours' height."""
    step = max_radius / RADIUS_BINS
    rings = np.clip((d / step).astype(int), 0, RADIUS_BINS - 1)
    highest = np.full(RADIUS_BINS, -np.inf)
    np.maximum.at(highest, rings, z)
    seen = np.nonzero(np.isfinite(highest))[0]
    return (np.arange(RADIUS_BINS) + 0.5) * step, np.interp(np.arange(RADIUS_BINS), seen, highest[seen])


def section_outlines(radius: np.ndarray, heights: np.ndarray, centres: np.ndarray,
                     top: np.ndarray) -> list[np.ndarray]:
    """The (r, z) outlines of the cross-section {d <= r(z)} and {z <= h(d)}: per piece, the polyline from
    the axis round it back to the axis, or the closed loop of a piece that does not reach the axis (a thin
    cup wall the view cannot join to its floor).

    The section is mirrored about the axis and contoured at 1/2 (contourpy's marching squares); pieces
    smaller than MIN_PIECE_SHARE of the largest are dropped.
    """
    occupied = (centres[None, :] <= radius[:, None]) & (heights[:, None] <= top[None, :] + 0.5 * (heights[1] - heights[0]))
    grid = np.pad(np.concatenate([occupied[:, ::-1], occupied], axis=1), 1).astype(float)
    step_d, step_z = centres[1] - centres[0], heights[1] - heights[0]
    xs = np.concatenate([[-centres[-1] - step_d], -centres[::-1], centres, [centres[-1] + step_d]])
    zs = np.concatenate([[heights[0] - step_z], heights, [heights[-1] + step_z]])
    loops = [loop for loop in contourpy.contour_generator(xs, zs, grid).lines(0.5) if len(loop) > 3]
    if not loops:
        raise ReconstructionError("lathe: the profile encloses nothing")
    largest = max(abs(_area(loop)) for loop in loops)
    outlines = []
    for loop in loops:
        if abs(_area(loop)) < MIN_PIECE_SHARE * largest or loop[:, 0].max() <= 0.0:
            continue  # a speck, or the mirror image of a ring
        loop[:, 1] = np.clip(loop[:, 1], 0.0, heights[-1])  # marching squares' half-cell margins off
        outlines.append(loop if loop[:, 0].min() > 0.0 else _axis_half(loop))
    return outlines


def _axis_half(loop: np.ndarray) -> np.ndarray:
    """The d > 0 half of a loop symmetric about the axis, from its bottom crossing to its top one."""
    loop = loop[:-1] if np.allclose(loop[0], loop[-1]) else loop
    right = loop[:, 0] > 0.0
    starts = np.nonzero(right & ~np.roll(right, 1))[0]
    if len(starts) != 1:
        raise ReconstructionError("lathe: the profile meets the axis more than twice")
    loop, right = np.roll(loop, -starts[0], axis=0), np.roll(right, -starts[0])
    half = loop[: int(np.argmin(right))]
    if half[0, 1] > half[-1, 1]:
        half = half[::-1]
    return np.concatenate([[[0.0, half[0, 1]]], half, [[0.0, half[-1, 1]]]])


def _area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


class LatheModel(ViewpointModel):
    spec = ModelSpec(
        name="lathe", version="6", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.15, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="surface of revolution about a vertical axis met by the depth normals, profile from "
                    "depth and silhouette (Pottmann & Randrup 1998)",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=CLOUD_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]
        if len(points) < 50:
            raise ReconstructionError(f"lathe: {len(points)} object points above the support plane")
        axis = self._axis(points, seed)
        d = np.linalg.norm(points[:, :2] - axis, axis=1)
        max_radius = 1.5 * float(d.max())
        heights = np.linspace(0.0, float(points[:, 2].max()), HEIGHT_BINS)
        hull = _Silhouette(view).hull_profile(axis, heights, max_radius)
        radius = side_profile(d, points[:, 2], heights, hull)
        centres, top = top_profile(d, points[:, 2], max_radius)
        pieces = [trimesh.creation.revolve(outline, sections=SECTIONS)
                  for outline in section_outlines(radius, heights, centres, top)]
        for piece in pieces:
            if piece.volume < 0:
                piece.invert()
        solid = trimesh.util.concatenate(pieces)
        solid.apply_translation([axis[0], axis[1], 0.0])
        return solid

    @staticmethod
    def _axis(points: np.ndarray, seed: int) -> np.ndarray:
        import open3d as o3d  # here, not at the top: see mirror_complete

        pick = np.random.default_rng(seed).choice(len(points), min(NORMAL_POINTS, len(points)), replace=False)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[np.sort(pick)]))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NORMAL_NEIGHBOURS))
        return revolution_axis(np.asarray(cloud.points), np.asarray(cloud.normals))


def models() -> list[ViewpointModel]:
    return [LatheModel()]
