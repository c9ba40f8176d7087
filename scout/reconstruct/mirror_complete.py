"""``mirror-complete``: symmetry completion of the partial cloud (Bohg et al., ICRA 2011, "Mind the gap").

Tabletop objects are mostly mirror-symmetric about a vertical plane. Candidate planes (vertical,
over orientations and offsets behind the visible surface) reflect the observed cloud; a candidate is
penalised for every reflected point that lands in space the camera saw to be empty and rewarded
for points that land where the camera could not see. The best plane's reflection is merged with the
observation and the support plane under the object, oriented normals are estimated, and screened
Poisson reconstruction (open3d) gives a closed surface, cut to the region the points support.
Strong on symmetric objects seen from any side; slow (Poisson), and wrong when the object is not
mirror-symmetric or the best plane is ambiguous.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import (
    FREE,
    OCCLUDED,
    OUTSIDE,
    backproject,
    camera_center,
    horizontal_view_direction,
    visibility_labels,
)
from scout.reconstruct.support_extrude import close_height_map, height_map

# open3d is imported in the functions that use it: the CLI imports every model module to list the pool, and
# open3d (which loads scikit-learn) costs a second or more to import
if TYPE_CHECKING:
    import open3d as o3d

CLOUD_POINTS = 20_000  # observed points kept for the surface
SCORE_POINTS = 800  # observed points reflected to score each plane
ORIENTATIONS = 24  # plane normals over 180 degrees
OFFSETS = 16  # plane positions along each normal
OCCLUDED_REWARD = 0.1  # reward per reflected point that lands in unseen space, against 1 per violation
POISSON_DEPTH = 7
POISSON_SCALE = 2.0
VOXEL_SHARE = 0.015  # points are thinned to this share of the object's size before Poisson
NORMAL_NEIGHBOURS = 20
SUPPORT_SPACING_CELLS = 40  # support-plane samples along the footprint's longest side
CROP_MARGIN = 0.05  # share of the cloud's extent the surface may reach past it


def reflect(points: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Mirror images of points in the plane normal . x = offset (normal a unit vector)."""
    return points - 2.0 * (points @ normal - offset)[:, None] * normal


def _plane_scores(view: ViewInput, sample: np.ndarray, angles: np.ndarray, offsets: np.ndarray,
                  tolerance: float) -> np.ndarray:
    """Score (O, F) of vertical planes (normal angle, offset): the share of reflected points landing in
    seen-empty space, less a small reward for those landing where the camera could not see."""
    normals = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)  # (O, 3)
    distance = (sample @ normals.T).T[:, None, :] - offsets[:, :, None]  # (O, F, N)
    mirrored = sample - 2.0 * distance[..., None] * normals[:, None, None, :]  # (O, F, N, 3)
    labels = visibility_labels(view, mirrored.reshape(-1, 3), tolerance).reshape(distance.shape)
    # the view frames the whole object, so a point landing outside the image is empty space too
    empty = np.mean((labels == FREE) | (labels == OUTSIDE), axis=2)
    return empty - OCCLUDED_REWARD * np.mean(labels == OCCLUDED, axis=2)


class MirrorCompleteModel(ViewpointModel):
    spec = ModelSpec(
        name="mirror-complete", version="1", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 1.5, "gpu_memory_gb": 0.0},
        timeout_s=120.0,
        description="mirror-symmetry completion of the partial cloud + screened Poisson (Bohg et al. 2011)",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=CLOUD_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]
        if len(points) < 50:
            raise ReconstructionError(f"mirror-complete: {len(points)} object points above the support plane")
        import open3d as o3d

        normal, offset = self._symmetry_plane(view, points, seed)
        cloud = self._oriented_cloud(view, points, normal, offset)
        extent = float(np.ptp(np.asarray(cloud.points), axis=0).max())
        # a cube twice the cloud's size keeps Poisson's surface off the cube's faces, so it comes out closed
        mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud.voxel_down_sample(VOXEL_SHARE * extent), depth=POISSON_DEPTH, scale=POISSON_SCALE, n_threads=1)
        surface = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
        return self._crop(surface, np.asarray(cloud.points))

    @staticmethod
    def _symmetry_plane(view: ViewInput, points: np.ndarray, seed: int) -> tuple[np.ndarray, float]:
        """The vertical plane whose reflection of the cloud best agrees with what the camera saw: a grid
        over orientations and offsets, then a finer grid around the best candidate."""
        sample = points[np.random.default_rng(seed).choice(len(points), min(SCORE_POINTS, len(points)),
                                                           replace=False)]
        extent = float(np.ptp(points[:, :2], axis=0).max())
        tolerance = max(0.02 * extent, 0.002)
        toward = horizontal_view_direction(view)
        angle_step = math.pi / ORIENTATIONS
        angles = math.atan2(toward[1], toward[0]) + np.arange(ORIENTATIONS) * angle_step - math.pi / 2
        normals = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
        along = sample @ normals.T  # (N, O)
        # offsets from the visible surface's front to a little past its back, along each normal
        offsets = along.min(axis=0)[:, None] + np.linspace(0.0, 1.0, OFFSETS) * (
            np.ptp(along, axis=0)[:, None] + 0.5 * extent)  # (O, F)
        score = _plane_scores(view, sample, angles, offsets, tolerance)
        o, f = np.unravel_index(int(np.argmin(score)), score.shape)
        offset_step = float(offsets[o, 1] - offsets[o, 0])
        fine_angles = angles[o] + np.linspace(-0.5, 0.5, 5) * angle_step
        fine_offsets = np.broadcast_to(offsets[o, f] + np.linspace(-1.0, 1.0, 9) * offset_step, (5, 9))
        fine = _plane_scores(view, sample, fine_angles, fine_offsets, tolerance)
        o, f = np.unravel_index(int(np.argmin(fine)), fine.shape)
        angle = fine_angles[o]
        return np.array([math.cos(angle), math.sin(angle), 0.0]), float(fine_offsets[o, f])

    @staticmethod
    def _oriented_cloud(view: ViewInput, points: np.ndarray, normal: np.ndarray,
                        offset: float) -> o3d.geometry.PointCloud:
        """Observed points (normals toward the camera), their mirror images and the support-plane footprint."""
        import open3d as o3d

        observed = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        observed.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NORMAL_NEIGHBOURS))
        observed.orient_normals_towards_camera_location(camera_center(view))
        normals = np.asarray(observed.normals)
        mirrored = reflect(points, normal, offset)
        mirrored_normals = normals - 2.0 * (normals @ normal)[:, None] * normal
        merged = np.concatenate([points, mirrored])
        base = support_samples(merged)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate([merged, base])))
        cloud.normals = o3d.utility.Vector3dVector(np.concatenate(
            [normals, mirrored_normals, np.tile([0.0, 0.0, -1.0], (len(base), 1))]))
        return cloud

    @staticmethod
    def _crop(surface: trimesh.Trimesh, cloud: np.ndarray) -> trimesh.Trimesh:
        """The Poisson piece with most vertices around the points, intersected with their (slightly grown) box.

        This removes Poisson's balloons and stray pieces away from the data and keeps the surface closed,
        which density trimming would not.
        """
        low, high = cloud.min(axis=0), cloud.max(axis=0)
        margin = CROP_MARGIN * float(np.max(high - low))
        low, high = low - margin, high + margin
        low[2] = 0.0  # nothing below the support plane

        def inside(points: np.ndarray) -> np.ndarray:
            return np.all((points >= low) & (points <= high), axis=1)

        pieces = surface.split(only_watertight=False)
        piece = max(pieces, key=lambda p: int(inside(p.vertices).sum()), default=None)
        if piece is None or not inside(piece.vertices).any():
            raise ReconstructionError("mirror-complete: no piece of the Poisson surface lies around the points")
        if piece.is_volume:
            return trimesh.boolean.intersection([piece, trimesh.creation.box(bounds=np.stack([low, high]))],
                                                engine="manifold")
        # manifold needs a closed, consistently wound input; other pieces are cut face by face instead
        return piece.submesh([np.nonzero(inside(piece.triangles_center))[0]], append=True)


def support_samples(points: np.ndarray) -> np.ndarray:
    """Samples of the support plane under the cloud: the centres of its closed footprint's cells at z = 0."""
    spacing = float(np.ptp(points[:, :2], axis=0).max()) / SUPPORT_SPACING_CELLS
    heights, origin = height_map(points, spacing)
    centres = origin + (np.argwhere(close_height_map(heights) > 0) + 0.5) * spacing
    return np.concatenate([centres, np.zeros((len(centres), 1))], axis=1)


def models() -> list[ViewpointModel]:
    return [MirrorCompleteModel()]
