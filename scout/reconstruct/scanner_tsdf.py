"""``scanner-tsdf@N``: a simulated structured-light scanner that captures N noisy depth maps around the
object and fuses them by TSDF integration (open3d), the view-invariant baseline of the SCOUT paper.

The N views lie on two rings, N/2 at 50° elevation (high enough to see into cups) and N/2 at −30°.
The lower ring stands for the second pass of a flip scan (the object turned over on the turntable),
written in the object's frame, so the fused surface closes underneath. Depth maps are rendered by scout.render, corrupted by the
structured-light model of scout.reconstruct.depth_noise and integrated in the world frame, so the
output mesh is in world coordinates. The voxel size follows the pixel footprint on the object, so it
scales with the object's size and the sensor's resolution.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

# open3d's OpenMP threads spin while waiting; on a loaded machine (Dask workers, parallel tests) that made
# TSDF integration 20-50x slower. Passive waiting must be chosen before libgomp loads, i.e. before open3d.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from scout.errors import InvalidInputError  # noqa: E402
from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInvariantModel  # noqa: E402
from scout.reconstruct.depth_noise import StructuredLightNoise, apply_structured_light_noise  # noqa: E402
from scout.render.camera import Camera, bounding_sphere  # noqa: E402

# open3d is imported in the functions that use it, as in mirror_complete
if TYPE_CHECKING:
    import open3d as o3d

# The paper's structured-light scan takes 289 s (the pass column's latency, REFERENCE.md §"Deferral");
# we read it as 16 views, so one captured view costs 289 / 16 ≈ 18 s.
CAPTURE_S_PER_VIEW = 289.0 / 16.0
RING_ELEVATIONS = (50.0, -30.0)  # degrees: the upright pass (sees into cups) and the flipped pass
VIEW_COUNTS = (4, 8, 16)
HOLE_FILL_RADIUS = 0.1  # fill holes up to this fraction of the object's bounding radius
MIN_KEPT_COMPONENT = 0.02  # drop fused fragments with fewer faces than this share of the largest one


def ring_views(rings: tuple[tuple[float, int], ...]) -> list[tuple[float, float]]:
    """(elevation, azimuth) of views on rings of (elevation, count), each ring turned by a share of its step."""
    if not rings or any(count < 1 for _, count in rings):
        raise InvalidInputError(f"camera rings {rings} need at least one ring of at least one view")
    return [(elevation, (i + ring / len(rings)) * 360.0 / count % 360.0)
            for ring, (elevation, count) in enumerate(rings) for i in range(count)]


def scanner_rings(views: int) -> tuple[tuple[float, int], ...]:
    """The scanner's two passes (upright and flipped), half of the ``views`` each."""
    if views < 2 or views % 2:
        raise InvalidInputError(f"scanner-tsdf needs an even number of views (two passes), got {views}")
    return tuple((elevation, views // 2) for elevation in RING_ELEVATIONS)


@dataclass(frozen=True)
class ScannerConfig:
    """One scanner configuration: how many views, the sensor's resolution and the fusion grid."""

    views: int
    resolution: int = 256  # square depth images, pixels
    fov_y_deg: float = 40.0
    voxel_pixels: float = 1.5  # voxel edge as a multiple of the pixel footprint at the object's centre
    trunc_voxels: float = 4.0  # TSDF truncation distance in voxels
    noise: StructuredLightNoise = field(default_factory=StructuredLightNoise)


def capture_depth_maps(mesh: trimesh.Trimesh, config: ScannerConfig,
                       seed: int) -> list[tuple[Camera, np.ndarray]]:
    """The scanner's N noisy depth maps of ``mesh`` with the cameras that took them."""
    from scout.render.backend import ObjectRenderer  # here, so listing models does not start OpenGL

    frames = []
    with ObjectRenderer(mesh, config.resolution, config.resolution, config.fov_y_deg) as renderer:
        for index, (elevation, azimuth) in enumerate(ring_views(scanner_rings(config.views))):
            camera = renderer.camera_for(elevation, azimuth)
            clean = renderer.render_depth(camera)
            frames.append((camera, apply_structured_light_noise(clean, camera.K, (seed, index), config.noise)))
    return frames


def voxel_size(camera: Camera, center: np.ndarray, voxel_pixels: float) -> float:
    """Voxel edge in metres: ``voxel_pixels`` times one pixel's footprint at the distance of ``center``."""
    distance = float(np.linalg.norm(camera.cam_to_world[:3, 3] - center))
    return voxel_pixels * distance / float(camera.K[1, 1])


def fuse_tsdf(frames: list[tuple[Camera, np.ndarray]], voxel_m: float, trunc_m: float) -> trimesh.Trimesh:
    """Integrate z-depth maps (OpenCV cameras, metres) into a TSDF; its zero level set without floaters."""
    import open3d as o3d

    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel_m, sdf_trunc=trunc_m, color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
    for camera, depth in frames:
        K = camera.K
        # scout's pixel (row, col) is the ray through (col + 0.5, row + 0.5); open3d samples pixel centres at
        # integer coordinates, so its principal point sits half a pixel lower
        intrinsic = o3d.camera.PinholeCameraIntrinsic(camera.width, camera.height, K[0, 0], K[1, 1],
                                                      K[0, 2] - 0.5, K[1, 2] - 0.5)
        blank = o3d.geometry.Image(np.zeros((camera.height, camera.width, 3), np.uint8))  # NoColor ignores it
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            blank, o3d.geometry.Image(np.ascontiguousarray(depth, np.float32)), depth_scale=1.0,
            depth_trunc=float(camera.far), convert_rgb_to_intensity=False)
        volume.integrate(rgbd, intrinsic, np.linalg.inv(camera.cam_to_world))  # extrinsic = world_to_cam
    return keep_main_components(volume.extract_triangle_mesh())


def fill_small_holes(mesh: trimesh.Trimesh, max_radius_m: float) -> trimesh.Trimesh:
    """``mesh`` with holes up to ``max_radius_m`` across triangulated (dropout pinholes, not real openings)."""
    import open3d as o3d

    tensor = o3d.t.geometry.TriangleMesh(o3d.core.Tensor(np.asarray(mesh.vertices, np.float64)),
                                         o3d.core.Tensor(np.asarray(mesh.faces, np.int64)))
    filled = tensor.fill_holes(hole_size=max_radius_m)
    # copy: the arrays are views of tensors freed when `filled` goes out of scope
    return trimesh.Trimesh(filled.vertex.positions.numpy().copy(), filled.triangle.indices.numpy().copy(),
                           process=False)


def keep_main_components(mesh: o3d.geometry.TriangleMesh, min_share: float = MIN_KEPT_COMPONENT) -> trimesh.Trimesh:
    """``mesh`` without the small fragments (noise floaters) that fusion leaves beside the object."""
    faces = np.array(mesh.triangles, dtype=np.int64)  # copies: open3d's buffers die with `mesh`
    if len(faces):
        labels, sizes, _ = mesh.cluster_connected_triangles()
        sizes = np.asarray(sizes)
        faces = faces[sizes[np.asarray(labels)] >= min_share * sizes.max()]
    out = trimesh.Trimesh(np.array(mesh.vertices, dtype=np.float64), faces, process=False)
    out.remove_unreferenced_vertices()
    return out


class ScannerTSDF(ViewInvariantModel):
    """Structured-light scanning with N views and TSDF fusion."""

    def __init__(self, config: ScannerConfig) -> None:
        self.config = config
        scanner_rings(config.views)  # fail early on a view count the passes cannot share
        self.spec = ModelSpec(
            name=f"scanner-tsdf@{config.views}",
            version="1",
            kind=ModelKind.VIEW_INVARIANT,
            inputs=("mesh",),
            declared_costs={"capture_s": CAPTURE_S_PER_VIEW * config.views, "gpu_memory_gb": 0.0},
            timeout_s=60.0 + 10.0 * config.views,
            description=f"simulated structured-light scanner, {config.views} depth views "
                        f"({config.resolution}x{config.resolution}) on two rings, TSDF fusion",
        )

    def reconstruct_object(self, mesh: trimesh.Trimesh, seed: int = 0) -> trimesh.Trimesh:
        frames = capture_depth_maps(mesh, self.config, seed)
        center, radius = bounding_sphere(mesh.vertices)
        voxel = voxel_size(frames[0][0], center, self.config.voxel_pixels)
        fused = fuse_tsdf(frames, voxel, self.config.trunc_voxels * voxel)
        if len(fused.faces) == 0:
            raise ReconstructionError(f"{self.spec.name}: TSDF fusion of {len(frames)} depth maps produced no "
                                      f"surface ({sum(int((d > 0).sum()) for _, d in frames)} valid pixels)")
        return fill_small_holes(fused, HOLE_FILL_RADIUS * radius)


def models() -> list[ScannerTSDF]:
    """Registry factory: one scanner per view count in VIEW_COUNTS."""
    return [ScannerTSDF(ScannerConfig(views=count)) for count in VIEW_COUNTS]
