"""``photogrammetry@N``: N photographs around the object, COLMAP incremental structure-from-motion
(pycolmap), the sparse points meshed by screened Poisson (open3d): a view-invariant pipeline whose
quality depends on the object's texture, as the paper says of such methods.

The photographs lie on rings around the object (see RINGS) under the ``surround`` lighting. SfM runs
with the known pinhole intrinsics held fixed; its arbitrary frame is mapped to the world by the
similarity (Procrustes with scale) that takes the SfM camera centres onto the rig's true camera centres, which a
turntable rig knows. Every step is seeded and single-threaded where threads change results, so the
same object and seed give the same mesh. Textureless objects
give SIFT nothing to match: an object without texture or colours fails at once, and one whose texture is
too plain makes SfM register too few images, or poses that disagree with the rig; either way the model
raises ReconstructionError, a recorded failure.
"""

from __future__ import annotations

import os
import tempfile
import zlib  # noqa: F401  must load before pycolmap: with pycolmap first, PIL's PNG writer crashed (double free)
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see scanner_tsdf: open3d's OpenMP spins otherwise

import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from PIL import Image  # noqa: E402

from scout.errors import InvalidInputError  # noqa: E402
from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInvariantModel  # noqa: E402
from scout.reconstruct.scanner_tsdf import ring_views  # noqa: E402
from scout.render.camera import Camera  # noqa: E402

# open3d and pycolmap are imported in the functions that use them, as in mirror_complete (zlib above still loads
# first)
if TYPE_CHECKING:
    import open3d as o3d
    import pycolmap

CAPTURE_S_PER_PHOTO = 3.0  # turntable step, settle and exposure of one photograph (an estimate)
# (elevation, count) rings per photo count: 24 photos on one ring, 15° apart (COLMAP registers views 15°
# apart reliably, 22.5° marginally); 36 adds a ring of 12 higher up that also sees the top.
RINGS = {24: ((25.0, 24),), 36: ((20.0, 24), (50.0, 12))}
LIGHTING = "surround"


@dataclass(frozen=True)
class PhotogrammetryConfig:
    """One photogrammetry configuration: photo count, resolution and the SfM / meshing thresholds."""

    photos: int
    # 768² photographs read natively by SIFT (first octave 0) with a lower peak threshold: at 384² (upsampled 2x,
    # COLMAP's default) a printed label spans ~200 px, its print blurs to a few hundred weak blobs per photo and
    # SfM registered 22/24 photos of a photo-labelled can with 12% pose misfit (a failure); at 768² all 24 with
    # 0.2-2% (benchmarks/bench_scanners.py --photo). Textureless scans still give SfM no model.
    resolution: int = 768  # square photographs, pixels
    fov_y_deg: float = 40.0
    min_registered_share: float = 0.5  # fewer registered photos than this share is a failure
    max_pose_error: float = 0.05  # RMS camera-centre misfit after alignment, as a share of the rig radius
    min_points: int = 100  # fewer triangulated points than this cannot carry a mesh
    max_reproj_px: float = 2.0  # points with a larger mean reprojection error are dropped
    min_track: int = 3  # points seen in fewer photos are dropped
    poisson_depth: int = 8
    trim_quantile: float = 0.05  # Poisson vertices with the lowest support densities are trimmed away
    sift_first_octave: int = 0  # COLMAP's default -1 upsamples each photo 2x first (4x the SIFT work at 768²)
    sift_peak_threshold: float = 0.004  # COLMAP's default 0.0067 drops the weaker blobs of soft print


def photo_rings(photos: int) -> tuple[tuple[float, int], ...]:
    """The ring layout of ``photos`` photographs (one of RINGS)."""
    if photos not in RINGS:
        raise InvalidInputError(f"photogrammetry has ring layouts for {sorted(RINGS)} photos, not {photos}")
    return RINGS[photos]


def take_photographs(mesh: trimesh.Trimesh, config: PhotogrammetryConfig) -> list[tuple[str, Camera, np.ndarray]]:
    """(file name, camera, RGB) of each photograph of ``mesh``."""
    from scout.render.backend import ObjectRenderer  # here, so listing models does not start OpenGL

    photos = []
    with ObjectRenderer(mesh, config.resolution, config.resolution, config.fov_y_deg) as renderer:
        for index, (elevation, azimuth) in enumerate(ring_views(photo_rings(config.photos))):
            camera = renderer.camera_for(elevation, azimuth)
            rgb, _, _ = renderer.render_camera(camera, LIGHTING)
            photos.append((f"photo_{index:03d}.png", camera, rgb))
    return photos


@contextmanager
def _quiet_colmap():
    """Silence COLMAP's per-image INFO logging for the duration (it is global state, so restore it)."""
    import pycolmap

    previous = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 2  # 0 INFO, 1 WARNING, 2 ERROR
    try:
        yield
    finally:
        pycolmap.logging.minloglevel = previous


def run_sfm(image_dir: Path, work_dir: Path, K: np.ndarray, seed: int,
            config: PhotogrammetryConfig) -> pycolmap.Reconstruction | None:
    """COLMAP incremental SfM over the PNGs in ``image_dir`` with fixed pinhole ``K``; the largest model or None."""
    import pycolmap

    database = work_dir / "database.db"
    reader = pycolmap.ImageReaderOptions(camera_model="PINHOLE",
                                         camera_params=f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}")
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = 1  # threads insert images in finishing order, so image ids (and SfM) would vary
    extraction.sift.first_octave = config.sift_first_octave
    extraction.sift.peak_threshold = config.sift_peak_threshold
    pycolmap.extract_features(database, image_dir, camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                              extraction_options=extraction, device=pycolmap.Device.cpu)
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = int(seed)  # the default (-1) seeds RANSAC from the clock
    pycolmap.match_exhaustive(database, verification_options=verification, device=pycolmap.Device.cpu)
    options = pycolmap.IncrementalPipelineOptions()
    options.ba_refine_focal_length = False
    options.ba_refine_principal_point = False
    options.ba_refine_extra_params = False
    options.num_threads = options.mapper.num_threads = 1  # multi-threaded mapping does not repeat bit for bit
    options.random_seed = int(seed)
    options.mapper.random_seed = int(seed)
    options.triangulation.random_seed = int(seed)
    output = work_dir / "sparse"
    output.mkdir()
    models = pycolmap.incremental_mapping(database, image_dir, output, options=options)
    if not models:
        return None
    return max(models.values(), key=lambda model: model.num_reg_images())


def world_points(model: pycolmap.Reconstruction, cameras: dict[str, Camera],
                 config: PhotogrammetryConfig, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Filtered sparse points in the world frame, and for each the mean world centre of the photos seeing it."""
    registered = [image for image in model.images.values() if image.has_pose]
    sfm_centres = np.array([image.projection_center() for image in registered])
    true_centres = np.array([cameras[image.name].cam_to_world[:3, 3] for image in registered])
    sfm_to_world, aligned, _ = trimesh.registration.procrustes(sfm_centres, true_centres, reflection=False,
                                                                scale=True)  # similarity: the SfM scale is free
    misfit = np.sqrt(np.mean(np.sum((aligned - true_centres) ** 2, axis=1)))
    distance = float(np.mean(np.linalg.norm(true_centres - true_centres.mean(axis=0), axis=1)))
    if misfit > config.max_pose_error * distance:
        raise ReconstructionError(f"{name}: SfM camera poses disagree with the rig (RMS centre misfit "
                                  f"{misfit:.3g} m after alignment, > {config.max_pose_error:.0%} of the "
                                  f"{distance:.3g} m rig radius); matches were likely ambiguous")
    centre_of = {image.image_id: true_centres[i] for i, image in enumerate(registered)}
    points, viewers = [], []
    for point in model.points3D.values():
        elements = point.track.elements
        if len(elements) < config.min_track or point.error > config.max_reproj_px:
            continue
        points.append(point.xyz)
        viewers.append(np.mean([centre_of[e.image_id] for e in elements], axis=0))
    if len(points) < config.min_points:
        raise ReconstructionError(f"{name}: SfM triangulated {len(points)} reliable points "
                                  f"(track >= {config.min_track}, error <= {config.max_reproj_px} px), "
                                  f"fewer than the {config.min_points} a mesh needs")
    return trimesh.transform_points(np.asarray(points), sfm_to_world), np.asarray(viewers)


def poisson_mesh(points: np.ndarray, viewers: np.ndarray, config: PhotogrammetryConfig) -> trimesh.Trimesh:
    """Screened Poisson surface of the points (normals towards their photos), trimmed where support is thin."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud, kept = cloud.remove_statistical_outlier(nb_neighbors=20, std_ratio=2.0)
    viewers = viewers[np.asarray(kept)]
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=20))
    normals = np.asarray(cloud.normals)
    flip = np.sum(normals * (viewers - np.asarray(cloud.points)), axis=1) < 0
    normals[flip] *= -1.0
    cloud.normals = o3d.utility.Vector3dVector(normals)
    mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        cloud, depth=config.poisson_depth, n_threads=1)  # one thread: threaded Poisson varies run to run
    densities = np.asarray(densities)
    mesh.remove_vertices_by_mask(densities < np.quantile(densities, config.trim_quantile))
    box = cloud.get_axis_aligned_bounding_box()
    mesh = mesh.crop(box.scale(1.1, box.get_center()))
    return trimesh.Trimesh(np.array(mesh.vertices, dtype=np.float64), np.array(mesh.triangles, dtype=np.int64))


def has_surface_detail(mesh: trimesh.Trimesh) -> bool:
    """Whether the surface carries a texture image or varying colours: the only detail SIFT can match on its
    photographs (an untextured mesh renders in one flat albedo, leaving shading alone)."""
    visual = mesh.visual
    if not visual.defined:
        return False
    if visual.kind == "texture":
        material = visual.material
        return getattr(material, "image", None) is not None or getattr(material, "baseColorTexture", None) is not None
    colors = np.asarray(visual.vertex_colors if visual.kind == "vertex" else visual.face_colors)[:, :3]
    return bool(np.ptp(colors, axis=0).max() > 0)


class Photogrammetry(ViewInvariantModel):
    """Photogrammetry with N photographs: SfM sparse points, rig-aligned, Poisson-meshed."""

    def __init__(self, config: PhotogrammetryConfig) -> None:
        self.config = config
        photo_rings(config.photos)  # fail early on a count without a ring layout
        self.spec = ModelSpec(
            name=f"photogrammetry@{config.photos}",
            version="2",
            kind=ModelKind.VIEW_INVARIANT,
            inputs=("mesh",),
            declared_costs={"capture_s": CAPTURE_S_PER_PHOTO * config.photos, "gpu_memory_gb": 0.0},
            timeout_s=120.0 + 5.0 * config.photos,
            description=f"{config.photos} photographs ({config.resolution}x{config.resolution}, {LIGHTING} "
                        f"lighting) on two rings, COLMAP SfM with known intrinsics, Poisson mesh",
        )

    def reconstruct_object(self, mesh: trimesh.Trimesh, seed: int = 0) -> trimesh.Trimesh:
        name, config = self.spec.name, self.config
        if not has_surface_detail(mesh):  # SfM built no model on such scans (the ycb-pip STLs): fail before its cost
            raise ReconstructionError(f"{name}: the object has no texture or colours, so its photographs would show "
                                      "flat shading only and give SIFT nothing distinctive to match")
        photos = take_photographs(mesh, config)
        cameras = {file_name: camera for file_name, camera, _ in photos}
        with tempfile.TemporaryDirectory(prefix="scout-photogrammetry-") as tmp, _quiet_colmap():
            work = Path(tmp)
            image_dir = work / "images"
            image_dir.mkdir()
            for file_name, _, rgb in photos:
                Image.fromarray(rgb).save(image_dir / file_name)
            model = run_sfm(image_dir, work, photos[0][1].K, seed, config)
            registered = 0 if model is None else model.num_reg_images()
            if registered < max(3, config.min_registered_share * config.photos):
                raise ReconstructionError(f"{name}: SfM registered {registered}/{config.photos} photographs "
                                          f"(needs {config.min_registered_share:.0%}); the object's texture "
                                          f"gives too few distinctive features")
            points, viewers = world_points(model, cameras, config, name)
        return poisson_mesh(points, viewers, config)


def models() -> list[Photogrammetry]:
    """Registry factory: one photogrammetry pipeline per ring layout in RINGS."""
    return [Photogrammetry(PhotogrammetryConfig(photos=count)) for count in sorted(RINGS)]
