"""``convex-hull``: the convex hull of the observed surface and its footprint on the support plane.

The masked depth is back-projected and every point is also dropped straight down onto z = 0 (the object
stands on the plane under what the view sees); the convex hull of both (Quickhull, Barber et al. 1996,
through trimesh and qhull) is a closed solid: the convex completion that single-view grasping pipelines
fall back on for unknown objects. It keeps a box's or a can's sharp edges and flat faces exactly, and
bridges every concavity (mugs, bowls, tools, handles).
"""

from __future__ import annotations

import numpy as np
import trimesh

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import backproject

MAX_POINTS = 20_000


class ConvexHullModel(ViewpointModel):
    spec = ModelSpec(
        name="convex-hull", version="1", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 0.1, "gpu_memory_gb": 0.0},
        timeout_s=60.0,
        description="convex hull of the back-projected depth and its footprint on the support plane",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        points = backproject(view, max_points=MAX_POINTS, seed=seed)
        points = points[points[:, 2] > 0.0]
        if len(points) < 10:
            raise ReconstructionError(f"convex-hull: {len(points)} object points above the support plane")
        footprint = points * np.array([1.0, 1.0, 0.0])
        hull = trimesh.convex.convex_hull(np.concatenate([points, footprint]))
        if hull.volume <= 0.0:
            raise ReconstructionError("convex-hull: the observed points span no volume")
        return hull


def models() -> list[ViewpointModel]:
    return [ConvexHullModel()]
