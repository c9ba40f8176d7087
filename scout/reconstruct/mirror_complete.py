"""``mirror-complete``: symmetry completion of the partial cloud (Bohg et al., ICRA 2011, "Mind the gap").

Tabletop objects are mostly mirror-symmetric about a vertical plane (found as in scout.reconstruct.symmetry).
The plane's reflection of the observed cloud is merged with the observation, with walls under the footprint's
edge where neither the view nor its mirror image shows a side (version 2: without them Poisson's surface
ballooned under a can's lid seen from above), and with the support plane under the object; oriented normals
are estimated, and screened Poisson reconstruction (open3d) gives a closed surface, cut to the region the
points support. Strong on symmetric objects seen from any side; slow (Poisson), wrong when the object is not
mirror-symmetric or the best plane is ambiguous, and the walls straighten the sloped sides of cups and bowls.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh
from scipy.ndimage import binary_erosion, distance_transform_edt, gaussian_filter

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import OCCLUDED, backproject, camera_center, visibility_labels
from scout.reconstruct.support_extrude import close_height_map, height_map
from scout.reconstruct.symmetry import MirrorPlane, symmetry_plane

# open3d is imported in the functions that use it: the CLI imports every model module to list the pool, and
# open3d (which loads scikit-learn) costs a second or more to import
if TYPE_CHECKING:
    import open3d as o3d

CLOUD_POINTS = 20_000  # observed points kept for the surface
POISSON_DEPTH = 7
POISSON_SCALE = 2.0
VOXEL_SHARE = 0.015  # points are thinned to this share of the object's size before Poisson
NORMAL_NEIGHBOURS = 20
SUPPORT_SPACING_CELLS = 40  # support-plane samples along the footprint's longest side
CROP_MARGIN = 0.05  # share of the cloud's extent the surface may reach past it


class MirrorCompleteModel(ViewpointModel):
    spec = ModelSpec(
        name="mirror-complete", version="2", kind=ModelKind.VIEWPOINT_DEPENDENT,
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

        cloud = self._oriented_cloud(view, points, symmetry_plane(view, points, seed))
        extent = float(np.ptp(np.asarray(cloud.points), axis=0).max())
        # a cube twice the cloud's size keeps Poisson's surface off the cube's faces, so it comes out closed
        mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud.voxel_down_sample(VOXEL_SHARE * extent), depth=POISSON_DEPTH, scale=POISSON_SCALE, n_threads=1)
        surface = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
        return self._crop(surface, np.asarray(cloud.points))

    @staticmethod
    def _oriented_cloud(view: ViewInput, points: np.ndarray, plane: MirrorPlane) -> o3d.geometry.PointCloud:
        """Observed points (normals toward the camera), their mirror images, the sides neither shows (walls) and
        the support-plane footprint."""
        import open3d as o3d

        observed = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        observed.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NORMAL_NEIGHBOURS))
        observed.orient_normals_towards_camera_location(camera_center(view))
        normals = np.asarray(observed.normals)
        mirrored = plane.reflect(points)
        mirrored_normals = normals - 2.0 * (normals @ plane.normal)[:, None] * plane.normal
        merged = np.concatenate([points, mirrored])
        footprint = closed_footprint(merged)
        walls, wall_normals = wall_samples(view, footprint, plane)
        base = support_samples(footprint)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate([merged, walls, base])))
        cloud.normals = o3d.utility.Vector3dVector(np.concatenate(
            [normals, mirrored_normals, wall_normals, np.tile([0.0, 0.0, -1.0], (len(base), 1))]))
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


def closed_footprint(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The cloud's closed height map on the support plane, its grid origin and its cell size (SUPPORT_SPACING_CELLS
    cells along the footprint's longest side)."""
    spacing = float(np.ptp(points[:, :2], axis=0).max()) / SUPPORT_SPACING_CELLS
    heights, origin = height_map(points, spacing)
    return close_height_map(heights), origin, spacing


def wall_samples(view: ViewInput, footprint_map: tuple[np.ndarray, np.ndarray, float],
                 plane: MirrorPlane) -> tuple[np.ndarray, np.ndarray]:
    """Samples (and outward normals) of the sides that neither the view nor its mirror image shows: the closed
    footprint's edge, from the support plane up to the cloud's height there, kept where the camera's view and
    the mirrored camera's view are both blocked (a symmetric object hides the same from both). Without them
    Poisson balloons outward wherever the cloud has no sides, as under a can's lid seen from above."""
    closed, origin, spacing = footprint_map
    footprint = closed > 0
    edge = np.argwhere(footprint & ~binary_erosion(footprint))
    inside = distance_transform_edt(footprint) - distance_transform_edt(~footprint)  # signed distance, + inside
    gx, gy = np.gradient(gaussian_filter(inside, 1.0))
    outward = -np.stack([gx[edge[:, 0], edge[:, 1]], gy[edge[:, 0], edge[:, 1]]], axis=1)
    outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-12)
    levels = (np.arange(int(np.ceil(closed.max() / spacing))) + 0.5) * spacing
    cell, level = np.nonzero(levels[None, :] < closed[edge[:, 0], edge[:, 1]][:, None])
    xy = origin + (edge[cell] + 0.5) * spacing
    samples = np.column_stack([xy, levels[level]])
    hidden = ((visibility_labels(view, samples, plane.tolerance) == OCCLUDED)
              & (visibility_labels(view, plane.reflect(samples), plane.tolerance) == OCCLUDED))
    return samples[hidden], np.column_stack([outward[cell], np.zeros(len(cell))])[hidden]


def support_samples(footprint_map: tuple[np.ndarray, np.ndarray, float]) -> np.ndarray:
    """Samples of the support plane under the cloud: the centres of its closed footprint's cells at z = 0."""
    closed, origin, spacing = footprint_map
    centres = origin + (np.argwhere(closed > 0) + 0.5) * spacing
    return np.concatenate([centres, np.zeros((len(centres), 1))], axis=1)


def models() -> list[ViewpointModel]:
    return [MirrorCompleteModel()]
