"""Local point-to-point ICP (open3d) with a coarse-to-fine correspondence schedule and an optional bounded scale."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import open3d as o3d


def point_cloud(points: np.ndarray) -> o3d.geometry.PointCloud:
    import open3d as o3d  # here, not at the top: open3d (and the scikit-learn it loads) costs ~1 s per CLI start

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))


def clamp_scale(transform: np.ndarray, src_center: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """Similarity with its scale clipped into ``bounds``, keeping where src's centre lands."""
    linear = transform[:3, :3]
    scale = float(np.cbrt(np.linalg.det(linear)))
    clipped = float(np.clip(scale, *bounds))
    if clipped == scale:
        return transform
    out = transform.copy()
    out[:3, :3] = linear * (clipped / scale)
    out[:3, 3] = transform[:3, :3] @ src_center + transform[:3, 3] - out[:3, :3] @ src_center
    return out


def icp(source: o3d.geometry.PointCloud, target: o3d.geometry.PointCloud, init: np.ndarray,
        schedule: tuple[tuple[float, int], ...], with_scaling: bool = False,
        scale_bounds: tuple[float, float] = (0.8, 1.25)) -> np.ndarray:
    """4x4 refining ``init`` by point-to-point ICP over (max correspondence distance, iterations) stages."""
    from open3d.pipelines import registration as reg

    transform = np.asarray(init, dtype=np.float64)
    estimation = reg.TransformationEstimationPointToPoint(with_scaling)
    src_center = np.asarray(source.get_center())
    for max_distance, iterations in schedule:
        result = reg.registration_icp(source, target, max_distance, transform, estimation,
                                      reg.ICPConvergenceCriteria(max_iteration=iterations))
        if len(result.correspondence_set) < 3:  # no overlap at this radius: keep the last good pose
            break
        transform = np.asarray(result.transformation)
        if with_scaling:
            transform = clamp_scale(transform, src_center, scale_bounds)
    return transform
