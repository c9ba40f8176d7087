"""``convex-hull``: the convex hull of the observed surface, its mirror image and their footprint on the support
plane.

The masked depth is back-projected and every point is also dropped straight down onto z = 0 (the object
stands on the plane under what the view sees); the convex hull of both (Quickhull, Barber et al. 1996,
through trimesh and qhull) is a closed solid: the convex completion that single-view grasping pipelines
fall back on for unknown objects. What the view cannot show behind the object is completed by symmetry
(Bohg et al. 2011, scout.reconstruct.symmetry): the observed points' mirror images in the object's vertical
symmetry plane join the hull where they do not contradict the view and reach more than the plane's tolerance
past the observed hull (closer in, they are the plane's error, and would only inflate a box the view already
shows whole). It keeps a box's or a can's sharp edges and flat faces exactly, and bridges every concavity
(mugs, bowls, tools, handles).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import backproject
from scout.reconstruct.symmetry import consistent_reflection, symmetry_plane

MAX_POINTS = 20_000


def with_footprint(points: np.ndarray) -> np.ndarray:
    """The points and their drops onto the support plane z = 0."""
    return np.concatenate([points, points * np.array([1.0, 1.0, 0.0])])


CHUNK = 2048  # points tested against the hull's faces at a time: (points x faces) floats stay ~30 MB


def beyond_hull(hull_points: np.ndarray, points: np.ndarray, margin: float) -> np.ndarray:
    """The points more than ``margin`` outside the convex hull of ``hull_points`` (by the farthest face plane)."""
    equations = ConvexHull(hull_points).equations  # outward unit normals n and offsets d: n . x + d <= 0 inside
    outside = np.concatenate([(part @ equations[:, :3].T + equations[:, 3]).max(axis=1)
                              for part in np.array_split(points, max(1, -(-len(points) // CHUNK)))])
    return points[outside > margin]


class ConvexHullModel(ViewpointModel):
    spec = ModelSpec(
        name="convex-hull", version="2", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.2, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="convex hull of the back-projected depth, its mirror image and their footprint on the support "
                    "plane",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=MAX_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]
        if len(points) < 10:
            raise ReconstructionError(f"convex-hull: {len(points)} object points above the support plane")
        observed = with_footprint(points)
        plane = symmetry_plane(view, points, seed)
        mirrored = consistent_reflection(view, points, plane)
        try:
            mirrored = beyond_hull(observed, mirrored, plane.tolerance) if len(mirrored) else mirrored
        except QhullError:  # the observed points span no volume: refused below, as without the mirror image
            mirrored = mirrored[:0]
        hull = trimesh.convex.convex_hull(np.concatenate([observed, with_footprint(mirrored)]))
        if hull.volume <= 0.0:
            raise ReconstructionError("convex-hull: the observed points span no volume")
        return hull


def models() -> list[ViewpointModel]:
    return [ConvexHullModel()]
