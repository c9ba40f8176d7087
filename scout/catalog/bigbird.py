"""BigBIRD (and YCB ``berkeley_rgbd``, same format): object meshes and the real turntable views (REFERENCE D.3).

Layout read, per object ``<root>/<object>/``::

    NP<c>_<angle>.jpg               RGB of Carmine camera c (1-5) at turntable angle 0, 3, ..., 357
    NP<c>_<angle>.h5                "/depth" uint16 in 0.1 mm (divide by 10000 for metres), IR camera frame
    masks/NP<c>_<angle>_mask.pbm    object mask; object pixels are *black* (PBM bit 1), so it is read
                                    inverted, as voxlets does (``bb.mask = ~imread(...)``)
    calibration.h5                  /NP<c>_rgb_K, /NP<c>_depth_K (3x3), /H_NP<c>_from_NP5,
                                    /H_NP<c>_ir_from_NP5 (4x4, NP5 = reference camera)
    poses/NP5_<angle>_pose.h5       /H_table_from_reference_camera (4x4)
    meshes/poisson.ply | meshes/tsdf.ply, or (YCB berkeley_processed) poisson/ | tsdf/textured.obj

Accepted meshes, first present wins: MESH_FILES. They are all reconstructed from this rig, so they
sit in the turntable (table) frame the poses use. They are assumed to be in metres with z up from the
table. Other meshes (e.g. YCB google_16k) live in a different frame and are not accepted here.

Pose chain: ``H_cam_from_table = H_NPc_from_NP5 @ inv(H_table_from_reference_camera[angle])``. h5py reads
arrays as stored (row-major; MATLAB readers see them transposed), and a transposed copy is detected by
where the homogeneous row sits and fixed. Cameras use OpenCV axes. ``cam_to_world`` is expressed in scout's
canonical world frame, so it composes the same translation load_object_mesh applies to the mesh:
``cam_to_world = canonical_transform(mesh) @ inv(H_cam_from_table)``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import h5py
import numpy as np
from PIL import Image

from scout.catalog.categories import ycb_category
from scout.catalog.mesh_io import UNIT_TO_METRES, canonical_transform, read_mesh_file, uri_to_path
from scout.catalog.record import ObjectRecord
from scout.catalog.validate import check_limit, record_from_disk
from scout.errors import InvalidInputError, MissingResourceError, ScoutError

MESH_FILES = ("meshes/poisson.ply", "meshes/tsdf.ply", "poisson/textured.obj", "tsdf/textured.obj")
CAMERAS = ("NP1", "NP2", "NP3", "NP4", "NP5")
DEPTH_UNITS_PER_METRE = 10000.0  # BigBIRD depth maps are uint16 in 0.1 mm
_POSE_FILE = re.compile(r"^NP5_(\d+)_pose\.h5$")


@dataclass(frozen=True)
class RealView:
    """One real RGB-D capture with its camera in scout's canonical world frame (OpenCV axes).

    ``depth``/``mask`` read their files on each access (a full object has 600 captures; holding
    every depth map would take ~0.7 GB). The depth map is in the IR camera's frame, given by
    ``depth_K``/``depth_cam_to_world``, not registered to the RGB image.
    """

    camera: str
    angle: int
    elevation: float  # degrees of the camera centre above the support plane, seen from the bbox centre
    azimuth: float  # degrees about +z, same convention as scout.render.camera.orbit_camera
    rgb_path: Path
    depth_path: Path | None
    mask_path: Path | None
    K: np.ndarray
    cam_to_world: np.ndarray
    width: int
    height: int
    depth_K: np.ndarray | None = None
    depth_cam_to_world: np.ndarray | None = None

    @property
    def depth(self) -> np.ndarray | None:
        """Depth in metres (float32, 0 = no reading), or None when the capture has no .h5."""
        return read_depth(self.depth_path) if self.depth_path is not None else None

    @property
    def mask(self) -> np.ndarray | None:
        """Boolean object mask (True = object), or None when the capture has no mask file."""
        return read_mask(self.mask_path) if self.mask_path is not None else None


def read_depth(path: Path) -> np.ndarray:
    """A BigBIRD ``/depth`` map in metres."""
    with h5py.File(path, "r") as fh:
        if "depth" not in fh:
            raise InvalidInputError(f"{path} has no /depth dataset; BigBIRD depth files hold uint16 /depth")
        raw = np.asarray(fh["depth"])
    return raw.astype(np.float32) / np.float32(DEPTH_UNITS_PER_METRE)


def read_mask(path: Path) -> np.ndarray:
    """A BigBIRD mask as booleans, True on the object (the black, bit-1 pixels of the PBM)."""
    with Image.open(path) as image:
        return np.asarray(image.convert("L")) < 128


def _homogeneous(matrix: np.ndarray, key: str, path: Path) -> np.ndarray:
    """``matrix`` with its homogeneous row last (4x4: 0 0 0 1, 3x3 K: 0 0 1), transposing a transposed copy."""
    n = matrix.shape[0]
    if matrix.shape != (n, n) or n not in (3, 4):
        raise InvalidInputError(f"{path}:/{key} has shape {matrix.shape}; expected 3x3 or 4x4")
    last = np.eye(n)[-1]
    if not np.allclose(matrix[-1], last) and np.allclose(matrix[:, -1], last):
        matrix = matrix.T
    if not np.allclose(matrix[-1], last):
        raise InvalidInputError(f"{path}:/{key} is not a homogeneous {n}x{n} matrix (last row {matrix[-1]})")
    return matrix


def _read_matrix(fh: h5py.File, key: str, path: Path) -> np.ndarray:
    if key not in fh:
        raise MissingResourceError(
            f"{path} has no /{key}; BigBIRD calibration lists /NP<c>_rgb_K and /H_NP<c>_from_NP5")
    return _homogeneous(np.asarray(fh[key], dtype=float), key, path)


def bigbird_mesh(folder: Path) -> Path:
    """The first accepted mesh of an object folder (the first candidate, reported missing, if none)."""
    return next((folder / rel for rel in MESH_FILES if (folder / rel).is_file()), folder / MESH_FILES[0])


def pose_angles(folder: Path) -> list[int]:
    """Turntable angles with a pose file, ascending."""
    poses = folder / "poses"
    found = (_POSE_FILE.match(p.name) for p in poses.iterdir()) if poses.is_dir() else ()
    return sorted(int(m.group(1)) for m in found if m)


def _is_object_folder(path: Path) -> bool:
    return (path / "calibration.h5").is_file() or (path / "poses").is_dir()


def bigbird_records(root: Path, dataset: str = "bigbird", limit: int | None = None) -> list[ObjectRecord]:
    """Validated mesh records of every BigBIRD object folder under ``root`` (or ``root`` itself)."""
    root = Path(root)
    if not root.is_dir():
        raise MissingResourceError(f"BigBIRD root {root} is not a folder; expected <root>/<object>/calibration.h5")
    folders = [root] if _is_object_folder(root) else sorted(
        p for p in root.iterdir() if p.is_dir() and _is_object_folder(p))
    if not folders:
        raise InvalidInputError(f"no BigBIRD object folders under {root}; expected <root>/<object>/calibration.h5, "
                                f"poses/NP5_<angle>_pose.h5 and one of {', '.join(MESH_FILES)}")
    records = []
    for folder in folders[:check_limit(limit)]:
        mesh = bigbird_mesh(folder)
        category, category_source = ycb_category(folder.name)
        meta = {"layout": "bigbird", "folder": str(folder.resolve()), "mesh_file": str(mesh.relative_to(folder)),
                "n_angles": len(pose_angles(folder)), "category_source": category_source}
        record = record_from_disk(dataset, folder.name, category, mesh, "m", None, meta)
        problem = rig_problem(folder) if record.valid else None
        records.append(replace(record, valid=False, error=problem) if problem else record)
    return records


def rig_problem(folder: Path) -> str | None:
    """Why the object's real captures cannot be placed (a calibration or pose file missing, unreadable or without
    a key), or None: checked when the dataset is added, so generate never meets it object by object."""
    try:
        with h5py.File(folder / "calibration.h5", "r") as cal:
            for camera in CAMERAS:
                _rig_camera(cal, camera, folder / "calibration.h5")
        _ref_from_table(folder, pose_angles(folder))
    except ScoutError as exc:  # before OSError: MissingResourceError is a FileNotFoundError
        return str(exc)
    except FileNotFoundError:
        return f"{folder / 'calibration.h5'} does not exist; BigBIRD views need the rig calibration"
    except OSError as exc:  # h5py: not an HDF5 file, truncated
        return f"{folder}: a calibration or pose file is not readable HDF5 ({exc}); restore it from the dataset"
    return None


def _world_from_table(record: ObjectRecord) -> tuple[np.ndarray, float]:
    """The canonical transform load_object_mesh applies to this record's mesh, and the mesh height (m)."""
    mesh = read_mesh_file(uri_to_path(record.mesh_uri))
    mesh.apply_scale(UNIT_TO_METRES[record.units])
    return canonical_transform(mesh), float(mesh.extents[2])


def _view_angles(eye: np.ndarray, centre: np.ndarray) -> tuple[float, float]:
    d = eye - centre
    elevation = math.degrees(math.atan2(d[2], math.hypot(d[0], d[1])))
    return elevation, math.degrees(math.atan2(d[1], d[0])) % 360.0


def _rig_camera(cal: h5py.File, camera: str, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None,
                                                                 np.ndarray | None]:
    """(H_cam_from_NP5, rgb K, depth K, H_ir_from_NP5) of one Carmine camera; the IR pair is None if absent."""
    key = f"H_{camera}_from_NP5"
    from_ref = np.eye(4) if camera == "NP5" and key not in cal else _read_matrix(cal, key, path)
    K = _read_matrix(cal, f"{camera}_rgb_K", path)
    ir_key, depth_k_key = f"H_{camera}_ir_from_NP5", f"{camera}_depth_K"
    if ir_key not in cal or depth_k_key not in cal:
        return from_ref, K, None, None
    return from_ref, K, _read_matrix(cal, depth_k_key, path), _read_matrix(cal, ir_key, path)


def _ref_from_table(folder: Path, angles: list[int]) -> dict[int, np.ndarray]:
    """inv(H_table_from_reference_camera) per turntable angle."""
    out = {}
    for angle in angles:
        pose = folder / "poses" / f"NP5_{angle}_pose.h5"
        if not pose.is_file():
            raise MissingResourceError(f"{pose} does not exist; angles with poses: {pose_angles(folder)}")
        with h5py.File(pose, "r") as fh:
            out[angle] = np.linalg.inv(_read_matrix(fh, "H_table_from_reference_camera", pose))
    return out


def bigbird_views(root: Path, record: ObjectRecord, cameras: tuple[str, ...] = CAMERAS,
                  angles: list[int] | None = None) -> list[RealView]:
    """The real captures of ``record`` (camera-major; angles ascending, or as given), cameras in the canonical frame.

    ``angles=None`` takes every angle with a pose file and skips captures without an RGB image;
    explicitly named angles must all exist (MissingResourceError otherwise).
    """
    if not record.valid:
        raise InvalidInputError(f"BigBIRD object {record.name!r} is invalid ({record.error}); "
                                "its real views need its mesh to place the cameras")
    bad = [c for c in cameras if c not in CAMERAS]
    if bad:
        raise InvalidInputError(f"unknown BigBIRD cameras {bad}; the Carmine cameras are {CAMERAS}")
    folder = Path(root) / record.source_meta.get("source_name", record.name)
    calibration = folder / "calibration.h5"
    if not calibration.is_file():
        raise MissingResourceError(f"{calibration} does not exist; BigBIRD views need the rig calibration")
    strict = angles is not None
    ref_from_table = _ref_from_table(folder, list(angles) if strict else pose_angles(folder))
    world_from_table, mesh_height = _world_from_table(record)
    centre = np.array([0.0, 0.0, mesh_height / 2.0])
    views = []
    with h5py.File(calibration, "r") as cal:
        rig = {camera: _rig_camera(cal, camera, calibration) for camera in cameras}
    for camera, (from_ref, K, depth_K, ir_from_ref) in rig.items():
        for angle, ref_pose in ref_from_table.items():
            rgb = folder / f"{camera}_{angle}.jpg"
            if not rgb.is_file():
                if strict:
                    raise MissingResourceError(f"{rgb} does not exist")
                continue
            cam_to_world = world_from_table @ np.linalg.inv(from_ref @ ref_pose)
            depth = folder / f"{camera}_{angle}.h5"
            mask = folder / "masks" / f"{camera}_{angle}_mask.pbm"
            with Image.open(rgb) as image:
                width, height = image.size
            elevation, azimuth = _view_angles(cam_to_world[:3, 3], centre)
            views.append(RealView(
                camera=camera, angle=angle, elevation=elevation, azimuth=azimuth, rgb_path=rgb,
                depth_path=depth if depth.is_file() else None, mask_path=mask if mask.is_file() else None,
                K=K, cam_to_world=cam_to_world, width=width, height=height, depth_K=depth_K,
                depth_cam_to_world=(None if ir_from_ref is None else
                                    world_from_table @ np.linalg.inv(ir_from_ref @ ref_pose))))
    return views
