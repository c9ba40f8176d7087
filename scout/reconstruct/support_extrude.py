"""``support-extrude``: the visible surface extruded down to the support plane.

The masked depth is back-projected to the world, binned into a height map on the support plane
(highest point per cell), closed over small gaps, and every cell is filled from z = 0 up to its
height; marching cubes turns the filled voxels into a closed mesh. Strong on boxes and compact
objects seen from above; it fills concavities (mugs, bowls) and overhangs, and from low views it
misses the back of the object.
"""

from __future__ import annotations

import igl
import numpy as np
import trimesh
from scipy.ndimage import binary_closing, binary_fill_holes, distance_transform_edt, gaussian_filter

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import backproject

CELLS = 64  # height-map cells along the cloud's longest horizontal side
MAX_POINTS = 40_000
MIN_PITCH_M = 0.001
SMOOTHING_VOXELS = 0.6  # Gaussian sigma applied to the occupancy before marching cubes


def height_map(points: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Highest z per xy cell (0 where empty) and the xy of the grid origin, with a one-cell margin."""
    origin = points[:, :2].min(axis=0) - 1.5 * pitch
    cells = np.floor((points[:, :2] - origin) / pitch).astype(np.int64)
    shape = cells.max(axis=0) + 2
    heights = np.zeros(shape)
    np.maximum.at(heights, (cells[:, 0], cells[:, 1]), points[:, 2])
    return heights, origin


def close_height_map(heights: np.ndarray) -> np.ndarray:
    """Fill the footprint's pinholes and small gaps, giving new cells their nearest observed height."""
    observed = heights > 0
    footprint = binary_fill_holes(binary_closing(observed, iterations=2)) | observed
    _, (rows, cols) = distance_transform_edt(~observed, return_indices=True)
    return np.where(footprint, heights[rows, cols], 0.0)


class SupportExtrudeModel(ViewpointModel):
    spec = ModelSpec(
        name="support-extrude", version="1", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.1, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="visible depth surface extruded down to the support plane and closed",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=MAX_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]
        if len(points) < 10:
            raise ReconstructionError(f"support-extrude: {len(points)} object points above the support plane")
        pitch = max(float(np.ptp(points[:, :2], axis=0).max()) / CELLS, MIN_PITCH_M)
        heights, origin = height_map(points, pitch)
        heights = close_height_map(heights)
        return self._extrude(heights, origin, pitch)

    @staticmethod
    def _extrude(heights: np.ndarray, origin: np.ndarray, pitch: float) -> trimesh.Trimesh:
        """Marching cubes over the voxels under the height map; empty layers all round close the surface."""
        layers = int(np.ceil(heights.max() / pitch)) + 1
        # voxel centres at z = (k - 0.5) * pitch: layer 0 lies below the support plane and stays empty
        z = (np.arange(layers + 2) - 0.5) * pitch
        occupancy = ((z[None, None, :] > 0) & (z[None, None, :] <= heights[:, :, None])).astype(float)
        occupancy = np.pad(occupancy, ((1, 1), (1, 1), (0, 0)))
        field = gaussian_filter(occupancy, SMOOTHING_VOXELS)
        field[[0, -1]], field[:, [0, -1]], field[:, :, [0, -1]] = 0.0, 0.0, 0.0
        nx, ny, nz = field.shape
        gx, gy, gz = np.meshgrid(origin[0] + (np.arange(nx) - 0.5) * pitch,
                                 origin[1] + (np.arange(ny) - 0.5) * pitch, z, indexing="ij")
        grid = np.stack([gx.ravel(order="F"), gy.ravel(order="F"), gz.ravel(order="F")], axis=1)
        vertices, faces, _ = igl.marching_cubes(field.ravel(order="F"), grid, nx, ny, nz, 0.5)
        if len(faces) == 0:
            raise ReconstructionError("support-extrude: the extruded volume is empty")
        mesh = trimesh.Trimesh(vertices, faces, process=True)
        if mesh.volume < 0:
            mesh.invert()
        return mesh


def models() -> list[ViewpointModel]:
    return [SupportExtrudeModel()]
