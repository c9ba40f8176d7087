"""``lathe``: a surface of revolution about a vertical (gravity) axis, from the silhouette alone.

For a candidate axis standing on the support plane, every horizontal slice gets the largest circle
whose projection stays inside the (hole-filled) mask: the visual hull restricted to solids of
revolution. The axis is the farthest candidate whose solid still reaches the silhouette's bottom
contour (the lowest pixel of each column; nearer axes explain the outline too, with thinner solids,
farther ones leave the bottom contour uncovered), brought nearer by a bevelled foot's prior inset where
the view shows a side (a sharp corner at the contact explains the contour as well, from too far). A
profile that flares out from that base to a bulge (ball, fruit) has its underside hidden behind the
grazing rays: it is continued as the bulge's arc and the solid is scaled about the camera centre (which
keeps its image) until that underside stands on the plane. One view cannot tell a flat top from a cone
whose slope matches the rays over the silhouette's top, so the profile is cut where it starts to follow
that slope (flat-top prior); seen from above, where the silhouette shows no side at all, the height is a
prior share of the width. Needs no depth. Strong on cans and bottles seen from 35 to 75 degrees; weak
from the top, on balls and fruit (the underside is a guess), bowls, mugs, boxes and tools.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.ndimage import binary_erosion, binary_fill_holes, median_filter

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import camera_center, horizontal_view_direction, object_mask, pixel_rays

LEVELS = 48  # horizontal slices of the profile while searching the axis
FINE_LEVELS = 128  # slices of the output profile
ANGLES = 24  # points tested on each slice's circle
BISECTIONS = 8  # radius resolution while searching the axis: max_radius / 2**BISECTIONS
FINE_BISECTIONS = 12  # and of the output profile (at 8 its ~1 mm steps read as a flare at the base)
BOUNDARY_RAYS = 600  # silhouette-boundary pixels whose rays score an axis candidate
SECTIONS = 48  # facets around the output solid
BOTTOM_TOLERANCE_PX = 0.2  # mean bottom-contour miss (pixels at the contact's distance) still counted as explained
T_BISECTIONS = 5  # refinement steps of the axis distance
UNDERSIDE_MIN_RISE = 0.03  # base-to-bulge widening (share of the bulge radius) that says the underside is hidden
UNDERSIDE_MIN_SLOPE = 0.1  # and its mean slope dr/dz (a straight wall with a wobble is no flare)
UNDERSIDE_MAX_DEPTH = 1.2  # cap on the hidden underside's depth (share of the bulge radius)
UNDERSIDE_MAX_MISFIT = 0.06  # RMS misfit of the flank's arc (share of the rise): balls 0.01-0.04, rimmed cans 0.1+
FOOT_INSET = 0.002  # metres: prior inset of the contact edge under the base's widest radius (bevelled feet);
# 3 mm (the builtin cans' bevel) cost five real YCB containers 6.5% registered CD-L1, 2 mm 2%; over the
# ten-scan YCB set lathe 5 (2 mm) is neutral against lathe 3 (no inset): geo-mean CD-L1 ratio 1.001
UNSEEN_ASPECT = 1.0  # height / width prior of a solid whose side the view does not show (seen from above)


class _Silhouette:
    """The hole-filled mask, a fixed sample of its pixel rays and the camera, for scoring axis candidates."""

    def __init__(self, view: ViewInput, seed: int) -> None:
        self.view = view
        self.mask = binary_fill_holes(object_mask(view))
        self.mask_float = self.mask.astype(np.float32)
        vs, us = np.nonzero(self.mask)
        if len(us) < 10:
            raise ReconstructionError(f"lathe: the mask has {len(us)} pixels; too few to fit a profile")
        self.us, self.vs = us, vs
        bvs, bus = np.nonzero(self.mask & ~binary_erosion(self.mask))
        pick = np.random.default_rng(seed).choice(len(bus), min(BOUNDARY_RAYS, len(bus)), replace=False)
        self.rays = pixel_rays(view, bus[pick], bvs[pick])
        # the bottom contour: the lowest mask pixel of every column (what the base, or the underside, explains)
        cols = np.unique(us)
        lowest = np.full(view.width, -1)
        np.maximum.at(lowest, us, vs)
        lowest = lowest[cols]
        self.bottom_rays = pixel_rays(view, cols, lowest)
        self.eye = camera_center(view)
        self.world_to_cam = np.linalg.inv(view.cam_to_world)

    def top_ray(self) -> np.ndarray:
        """World direction of the ray through the middle of the silhouette's top row."""
        top = self.vs.min()
        return pixel_rays(self.view, np.array([np.median(self.us[self.vs == top])]), np.array([top]))[0]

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
        m = self.mask_float
        level = ((1 - fv) * ((1 - fu) * m[v, u] + fu * m[v, u + 1])
                 + fv * ((1 - fu) * m[v + 1, u] + fu * m[v + 1, u + 1]))
        result = np.zeros(points.shape[:-1], dtype=bool)
        result[ok] = level >= 0.5
        return result

    def carve(self, axes: np.ndarray, heights: np.ndarray, max_radius: float,
              bisections: int = BISECTIONS) -> np.ndarray:
        """Profiles (C, H): per axis candidate and height, the largest circle projecting inside the mask.

        The mask is hole-filled, so a circle inside it means the whole disc is inside, and concentric
        circles are nested: the fit is monotone in the radius and bisection finds it.
        """
        angles = np.linspace(0.0, 2.0 * math.pi, ANGLES, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (A, 2)
        centres = np.concatenate([np.broadcast_to(axes[:, None, :], (len(axes), len(heights), 2)),
                                  np.broadcast_to(heights[None, :, None], (len(axes), len(heights), 1))], axis=2)
        low = np.zeros(centres.shape[:2])
        high = np.full(centres.shape[:2], max_radius)
        axis_inside = self.inside(centres)
        for _ in range(bisections):
            mid = 0.5 * (low + high)
            points = centres[:, :, None, :].copy()
            points = np.broadcast_to(points, (*centres.shape[:2], ANGLES, 3)).copy()
            points[..., :2] += mid[..., None, None] * ring
            fits = self.inside(points).all(axis=2)
            low = np.where(fits, mid, low)
            high = np.where(fits, high, mid)
        return np.where(axis_inside, low, 0.0)

    def miss(self, axes: np.ndarray, heights: np.ndarray, profiles: np.ndarray,
             rays: np.ndarray | None = None) -> np.ndarray:
        """Per candidate, how far (metres, mean) the silhouette's boundary rays pass outside its solid.

        The solid's silhouette should reach the mask boundary everywhere, so the boundary rays should
        graze it; interior rays say nothing, since every candidate covers the mask's middle.
        """
        rays = self.rays if rays is None else rays
        dz = rays[:, 2]
        safe = np.where(np.abs(dz) < 1e-9, 1e-9, dz)
        t = (heights[None, :] - self.eye[2]) / safe[:, None]  # (N, H) ray parameter at each slice
        # float32: this is the model's hot loop (candidates x rays x slices)
        points = (self.eye[:2] + t[..., None] * rays[:, None, :2]).astype(np.float32)  # (N, H, 2)
        offsets = points[None] - axes[:, None, None, :].astype(np.float32)  # (C, N, H, 2)
        gap = np.sqrt(np.einsum("cnhk,cnhk->cnh", offsets, offsets)) - profiles[:, None, :].astype(np.float32)
        gap = np.where((t[None] > 0) & (profiles[:, None, :] > 0), gap, np.inf)
        return np.clip(gap.min(axis=2), 0.0, None).mean(axis=1)


def _plateau_start(heights: np.ndarray, profile: np.ndarray, slope: float) -> tuple[int, np.ndarray]:
    """The first slice whose reach r(z) + slope*z is within tolerance of its plateau (<= 1 when seen from
    above), and the reach of every occupied slice."""
    last = int(np.nonzero(profile > 0)[0][-1])
    reach = profile[: last + 1] + slope * heights[: last + 1]
    tolerance = 0.02 * profile.max() + 0.5 * slope * (heights[1] - heights[0])
    return int(np.nonzero(reach >= reach.max() - tolerance)[0][0]), reach


def _flat_top(heights: np.ndarray, profile: np.ndarray, slope: float) -> tuple[int, float]:
    """The top slice's index and the lid's height: where r(z) + slope*z reaches its plateau (the ambiguous
    cone starts).

    The first slice within the tolerance of the plateau stops short of it by up to tolerance / slope;
    the wall is carried on up at that slice's radius until its reach meets the plateau's (median) level.
    A plateau from the base means the silhouette shows no side (a view from above), so any height fits
    it; the top then comes from the UNSEEN_ASPECT prior instead of collapsing to a disc.
    """
    top, reach = _plateau_start(heights, profile, slope)
    last = len(reach) - 1
    if top <= 1:
        top = max(1, min(last, int(np.searchsorted(heights, 2.0 * UNSEEN_ASPECT * profile.max()))))
        return top, float(heights[top])
    plateau = float(np.median(reach[top:]))
    lid = heights[top] + max(0.0, plateau - reach[top]) / max(slope, 1e-6)
    return top, float(min(lid, heights[min(top + 1, last)] + (heights[1] - heights[0])))


class LatheModel(ViewpointModel):
    spec = ModelSpec(
        name="lathe", version="5", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.15, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="surface of revolution about a vertical axis fitted to the silhouette",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        sil = _Silhouette(view, seed)
        forward = horizontal_view_direction(view)[:2]
        lateral = np.array([-forward[1], forward[0]])
        contact = self._front_contact(sil)
        distance = float(np.linalg.norm(np.append(contact, 0.0) - sil.eye))
        span_px = max(np.ptp(sil.us), np.ptp(sil.vs)) + 1
        max_radius = 0.6 * span_px * distance / view.K[0, 0]
        heights = np.linspace(0.0, self._max_height(sil, contact, max_radius), LEVELS)

        def misses(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            axes = contact + offsets[:, :1] * forward + offsets[:, 1:] * lateral
            profiles = sil.carve(axes, heights, max_radius)
            return sil.miss(axes, heights, profiles), axes, profiles

        # The axis lies behind the front contact (t >= 0) near its line of sight (s ~ 0). Boundary rays
        # fix s sharply; along t every axis up to the true one explains the outline (a nearer axis gets
        # a thinner, leaning solid), the farther ones do not: take the farthest axis that explains it.
        ts = np.linspace(0.0, 1.4 * max_radius, 8)
        s_step = max_radius / 8.0
        lateral_offsets = np.arange(-2, 3) * s_step
        for _ in range(3):
            grid = np.array([(t, s) for s in lateral_offsets for t in ts])
            scores = misses(grid)[0].reshape(len(lateral_offsets), len(ts)).min(axis=1)
            best_s = lateral_offsets[int(np.argmin(scores))]
            s_step /= 2.0
            lateral_offsets = best_s + np.array([-s_step, 0.0, s_step])
        ts = np.linspace(0.0, 1.4 * max_radius, 28)
        scores, _, _ = misses(np.stack([ts, np.full_like(ts, best_s)], axis=1))
        if not np.isfinite(scores.min()):
            raise ReconstructionError("lathe: no solid of revolution fits inside the silhouette")
        # The far edge comes from the bottom contour alone: the lowest pixel of each column is what the
        # base (or the underside) must reach; the other boundary rays hardly change along t, and their
        # slice quantization would drown the bottom's signal in a mean over all of them.
        pixel = distance / view.K[0, 0]

        def bottom_miss(t: float) -> float:
            axis = contact + t * forward + best_s * lateral
            return float(sil.miss(axis[None], heights, sil.carve(axis[None], heights, max_radius),
                                  sil.bottom_rays)[0])

        first = int(np.argmin(scores))
        bottoms = [bottom_miss(t) for t in ts[first:]]
        threshold = min(bottoms) + BOTTOM_TOLERANCE_PX * pixel
        last = 0
        while last + 1 < len(bottoms) and bottoms[last + 1] <= threshold:
            last += 1
        near, far = ts[first + last], ts[min(first + last + 1, len(ts) - 1)]
        for _ in range(T_BISECTIONS):  # the far edge between the last explained and the next t
            mid = 0.5 * (near + far)
            if bottom_miss(mid) <= threshold:
                near = mid
            else:
                far = mid
        fine_heights = np.linspace(0.0, heights[-1], FINE_LEVELS)

        def fine_profile(t: float) -> tuple[np.ndarray, np.ndarray]:
            axis = contact + t * forward + best_s * lateral
            profile = sil.carve(axis[None], fine_heights, max_radius, FINE_BISECTIONS)[0]
            if not np.any(profile > 0):
                raise ReconstructionError("lathe: no solid of revolution fits inside the silhouette")
            return axis, median_filter(profile, size=3, mode="nearest")

        axis_xy, profile = fine_profile(near)
        slope = _cone_slope(sil)
        # A sharp base corner at the contact explains the bottom contour as well as the rounded or bevelled
        # foot that real containers stand on, from an axis farther by the foot's inset: take the foot where
        # the view shows a side (from above, the contact says little about the axis, and the nearer axis
        # would read the foot's band as a wall).
        if _plateau_start(fine_heights, profile, slope)[0] > 1:
            axis_xy, profile = fine_profile(max(0.0, near - FOOT_INSET))
        return self._solid(sil, axis_xy, fine_heights, profile, slope)

    @staticmethod
    def _front_contact(sil: _Silhouette) -> np.ndarray:
        """Where the ray through the lowest silhouette pixel meets the support plane z = 0."""
        bottom = sil.vs.max()
        cols = sil.us[sil.vs == bottom]
        ray = pixel_rays(sil.view, np.array([np.median(cols)]), np.array([bottom]))[0]
        if ray[2] > -1e-3:
            raise ReconstructionError("lathe: the camera does not look down onto the support plane "
                                      f"(ray z-component {ray[2]:.3g}); the object's base cannot be placed")
        return (sil.eye + (-sil.eye[2] / ray[2]) * ray)[:2]

    @staticmethod
    def _max_height(sil: _Silhouette, contact: np.ndarray, max_radius: float) -> float:
        """Upper bound of the object's height: the top silhouette ray's height over the axis range, capped."""
        ray = sil.top_ray()
        near = np.linalg.norm(contact - sil.eye[:2])
        reach = np.array([near, near + 2.0 * max_radius])
        height = (sil.eye[2] + ray[2] * reach / max(np.linalg.norm(ray[:2]), 1e-6)).max()
        return float(np.clip(height, 0.2 * max_radius, 6.0 * max_radius))

    @staticmethod
    def _solid(sil: _Silhouette, axis_xy: np.ndarray, heights: np.ndarray, profile: np.ndarray,
               slope: float) -> trimesh.Trimesh:
        top, lid = _flat_top(heights, profile, slope)
        radius = np.maximum(profile[: top + 1], 0.02 * profile.max())
        under_r, under_z = _underside(heights[: top + 1], radius)
        wall = [[radius[top], lid]] if lid > heights[top] + 1e-9 else np.zeros((0, 2))
        line = np.concatenate([[[0.0, under_z[0] if len(under_z) else 0.0]],
                               np.stack([under_r, under_z], axis=1).reshape(-1, 2),
                               np.stack([radius, heights[: top + 1]], axis=1), wall, [[0.0, lid]]])
        solid = trimesh.creation.revolve(line, sections=SECTIONS)
        solid.apply_translation([axis_xy[0], axis_xy[1], 0.0])
        if len(under_z):
            # a solid scaled about the camera centre keeps its image: the scale that puts the underside's
            # lowest point on the support plane keeps the silhouette and stands the solid on the plane
            depth = -float(under_z[0])
            scale = sil.eye[2] / (sil.eye[2] + depth)
            solid.apply_transform(trimesh.transformations.scale_matrix(scale, origin=sil.eye))
        return solid


def _cone_slope(sil: _Silhouette) -> float:
    """dr/dz of the ambiguous cone: what the rays over the top of the silhouette sweep has their slope."""
    top_ray = sil.top_ray()
    elevation = math.atan2(-top_ray[2], np.linalg.norm(top_ray[:2]))
    return 1.0 / math.tan(max(elevation, math.radians(1.0)))


def _underside(heights: np.ndarray, profile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hidden underside below a profile that flares out from its base: (radii, heights < 0), bottom first.

    Seen from above the horizon, a rounded underside (ball, fruit, a can's bevel) is hidden behind the
    rays that graze it, and the farthest axis that explains the bottom contour stands the visible part
    on the plane, cut where those rays leave it. If the profile widens from its base to a bulge, the
    arc with a vertical tangent at the bulge through the base is continued down to the axis (or to its
    lowest point, a flat base): the rounder-profile prior. A profile that does not widen gets nothing, nor
    one that widens by no more than the foot's inset (FOOT_INSET), which the axis placement put there, nor
    one whose flank is no arc (the rims and beads of cans).
    """
    empty = (np.zeros(0), np.zeros(0))
    lower = heights <= 0.5 * heights[-1] + 1e-12
    peak = int(np.argmax(np.where(lower, profile, -np.inf)))
    r_peak, z_peak, r_base = float(profile[peak]), float(heights[peak]), float(profile[0])
    rise = r_peak - r_base
    flare = rise - FOOT_INSET
    if peak < 2 or flare < UNDERSIDE_MIN_RISE * r_peak or rise < UNDERSIDE_MIN_SLOPE * z_peak:
        return empty
    # least-squares arc radius over the flank between base and bulge (vertical tangent at the bulge)
    z, r = heights[: peak + 1], profile[: peak + 1]
    lowest = (z_peak ** 2 + rise ** 2) / (2.0 * rise)
    candidates = lowest * np.geomspace(0.5, 2.0, 41)
    candidates = candidates[candidates >= z_peak]
    if not len(candidates):
        return empty
    fits = [r_peak - c + np.sqrt(np.maximum(c * c - (z - z_peak) ** 2, 0.0)) for c in candidates]
    misfits = [np.sqrt(np.mean((f - r) ** 2)) for f in fits]
    best = int(np.argmin(misfits))
    if misfits[best] > UNDERSIDE_MAX_MISFIT * rise:  # a rim or a bead, not a round flank
        return empty
    rho = float(candidates[best])
    centre = r_peak - rho
    bottom = z_peak - (math.sqrt(max(rho * rho - centre * centre, 0.0)) if centre < 0 else rho)
    depth = min(-bottom, UNDERSIDE_MAX_DEPTH * r_peak)
    if depth <= heights[1] - heights[0]:
        return empty
    zs = np.linspace(-depth, 0.0, max(3, int(round(depth / (heights[1] - heights[0])))), endpoint=False)
    rs = centre + np.sqrt(np.maximum(rho * rho - (zs - z_peak) ** 2, 0.0))
    return np.clip(rs, 0.0, None), zs


def models() -> list[ViewpointModel]:
    return [LatheModel()]
