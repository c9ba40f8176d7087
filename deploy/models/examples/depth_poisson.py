"""A standalone reconstruction program, the worked example of an external model (see depth-poisson.toml).

It reads the files scout's external adapter hands over (RGB image, z-depth .npy in metres, object mask, camera
JSON with K and the OpenCV camera-to-world pose), back-projects the object's depth pixels to world points,
meshes them with open3d (screened Poisson, or ball pivoting) and writes the mesh. It imports nothing from scout:
any program that reads these files and writes a mesh can take its place.

    python depth_poisson.py --image image.png --depth depth.npy --mask mask.png --camera camera.json \\
        --out mesh.ply [--seed 0] [--method poisson|ball-pivoting]

Exit codes: 0 mesh written, 1 meshing failed, 2 unusable input (messages on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import open3d as o3d
from PIL import Image

MIN_POINTS = 30
MAX_POINTS = 5000
POISSON_DEPTH = 6
DENSITY_QUANTILE = 0.05  # Poisson's least supported vertices (far from any point) are cut away


class InputError(Exception):
    """The files given cannot be reconstructed from."""


def back_project(depth: np.ndarray, mask: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """World points of the masked pixels with depth (OpenCV camera: x right, y down, z forward)."""
    v, u = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    z = depth[v, u].astype(np.float64)
    x = (u + 0.5 - K[0, 2]) * z / K[0, 0]
    y = (v + 0.5 - K[1, 2]) * z / K[1, 1]
    camera_points = np.column_stack([x, y, z])
    return camera_points @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def reconstruct(depth: np.ndarray, mask: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray,
                method: str = "poisson", seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a mesh through the object's visible surface."""
    points = back_project(depth, mask, K, cam_to_world)
    if len(points) < MIN_POINTS:
        raise InputError(f"only {len(points)} object pixels have depth (need {MIN_POINTS})")
    if len(points) > MAX_POINTS:
        points = points[np.random.default_rng(seed).choice(len(points), MAX_POINTS, replace=False)]
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    spacing = float(np.median(np.asarray(cloud.compute_nearest_neighbor_distance())))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=6 * spacing, max_nn=30))
    cloud.orient_normals_towards_camera_location(cam_to_world[:3, 3])
    if method == "ball-pivoting":
        radii = o3d.utility.DoubleVector([1.5 * spacing, 3 * spacing, 6 * spacing])
        mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(cloud, radii)
    else:
        # one thread, like every scout model process: open3d's default (all cores) oversubscribes a busy machine
        mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=POISSON_DEPTH,
                                                                                  n_threads=1)
        density = np.asarray(density)
        mesh.remove_vertices_by_mask(density < np.quantile(density, DENSITY_QUANTILE))
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def read_inputs(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    try:
        camera = json.loads(Path(args.camera).read_text())
        K, cam_to_world = np.asarray(camera["K"], float), np.asarray(camera["cam_to_world"], float)
        depth = np.load(args.depth, allow_pickle=False)
        mask = np.asarray(Image.open(args.mask).convert("L")) > 127
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"cannot read the inputs: {type(exc).__name__}: {exc}") from exc
    if depth.shape != mask.shape or K.shape != (3, 3) or cam_to_world.shape != (4, 4):
        raise InputError(f"inconsistent inputs: depth {depth.shape}, mask {mask.shape}, K {K.shape}, "
                         f"cam_to_world {cam_to_world.shape}")
    return depth, mask, K, cam_to_world


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("image", "depth", "mask", "camera", "out"):
        parser.add_argument(f"--{name}", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--method", choices=("poisson", "ball-pivoting"), default="poisson")
    args = parser.parse_args(argv)
    try:
        vertices, triangles = reconstruct(*read_inputs(args), method=args.method, seed=args.seed)
    except InputError as exc:
        print(f"depth_poisson: {exc}", file=sys.stderr)
        return 2
    if len(triangles) == 0:
        print("depth_poisson: meshing produced no triangles", file=sys.stderr)
        return 1
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles))
    if not o3d.io.write_triangle_mesh(args.out, mesh):
        print(f"depth_poisson: cannot write {args.out}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
