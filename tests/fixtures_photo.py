"""A real photograph-textured object for photogrammetry: the ycb-pip scans are STL (no UVs, no texture)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image


def photo_labelled_can(radius: float = 0.034, height: float = 0.10, segments: int = 96) -> trimesh.Trimesh:
    """A soup-can-sized cylinder whose label is a real photograph (matplotlib's grace_hopper.jpg, 512x600),
    wrapped once around it: a printed label as on a grocery scan; the lids take the photo's top row."""
    import matplotlib

    photo = Image.open(Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg").convert("RGB")
    theta = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    tt, zz = np.meshgrid(theta, np.linspace(0.0, height, 9))
    vertices = [np.stack([radius * np.cos(tt), radius * np.sin(tt), zz], -1).reshape(-1, 3)]
    uvs = [np.stack([tt / (2.0 * np.pi), 0.01 + 0.98 * zz / height], -1).reshape(-1, 2)]
    ring = segments + 1
    quads = np.array([[r * ring + s, r * ring + s + 1, (r + 1) * ring + s + 1, (r + 1) * ring + s]
                      for r in range(8) for s in range(segments)])
    faces = [quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]
    for z, outwards in ((0.0, -1), (height, 1)):  # the lids: a fan around the axis
        first = sum(len(v) for v in vertices)
        vertices.append(np.vstack([[0.0, 0.0, z], np.stack([radius * np.cos(theta[:-1]), radius * np.sin(theta[:-1]),
                                                            np.full(segments, z)], -1)]))
        uvs.append(np.full((segments + 1, 2), [0.5, 0.995]))
        fan = np.stack([np.zeros(segments, int), 1 + np.arange(segments), 1 + (np.arange(segments) + 1) % segments], 1)
        faces.append(first + (fan if outwards > 0 else fan[:, ::-1]))
    mesh = trimesh.Trimesh(np.concatenate(vertices), np.concatenate(faces), process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.concatenate(uvs), image=photo)
    return mesh
