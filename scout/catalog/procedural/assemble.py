"""Join textured parts into one watertight, single-texture mesh resting on z = 0."""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh
from PIL import Image

from scout.catalog.procedural.surface import Part, Surface, merge_surfaces
from scout.catalog.procedural.textures import as_pil
from scout.errors import ScoutError

MAX_ATLAS_PIXELS = 1 << 20
POSITION_DIGITS = 7  # vertices snap to a 0.1 µm grid
GUTTER = 4  # edge-replicated pixels around each chart, so mipmaps do not blend in a neighbour


class ProceduralMeshError(ScoutError):
    """A generated part is not a closed manifold surface (a bug in a shape generator)."""


def _shelves(sizes: list[tuple[int, int]], width: int) -> tuple[list[tuple[int, int]], int]:
    """Top-left corners of (h, w) rectangles packed in rows (tallest first) into ``width``; and the height."""
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i][0], i))
    corners: list[tuple[int, int]] = [(0, 0)] * len(sizes)
    x = y = shelf = 0
    for i in order:
        h, w = sizes[i]
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        corners[i] = (y, x)
        x, shelf = x + w, max(shelf, h)
    return corners, y + shelf


def pack_atlas(charts: list[tuple[Surface, np.ndarray]]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Pack the charts' images into one atlas; returns it and each chart's UVs remapped into it.

    Shelf packing keeps every image's size (scaled down together if the atlas would pass
    MAX_ATLAS_PIXELS); UVs are inset by half a pixel so sampling does not bleed into a neighbour.
    """
    sizes = [image.shape[:2] for _, image in charts]
    scale = min(1.0, float(np.sqrt(MAX_ATLAS_PIXELS / sum(h * w for h, w in sizes))))
    sizes = [(max(2, int(h * scale)), max(2, int(w * scale))) for h, w in sizes]
    padded = [(h + 2 * GUTTER, w + 2 * GUTTER) for h, w in sizes]
    width = max(max(w for _, w in padded), int(np.sqrt(sum(h * w for h, w in padded))))
    corners, height = _shelves(padded, width)
    atlas = np.empty((height, width, 3), np.uint8)
    atlas[:] = np.mean([image.reshape(-1, 3).mean(axis=0) for _, image in charts], axis=0).astype(np.uint8)
    uvs = []
    for (surface, image), (h, w), (y, x) in zip(charts, sizes, corners):
        if image.shape[:2] != (h, w):
            image = np.asarray(as_pil(image).resize((w, h), Image.Resampling.LANCZOS))
        atlas[y:y + h + 2 * GUTTER, x:x + w + 2 * GUTTER] = np.pad(image, ((GUTTER,) * 2, (GUTTER,) * 2, (0, 0)), "edge")
        y, x = y + GUTTER, x + GUTTER
        u, v = surface.uv[:, 0], surface.uv[:, 1]
        uvs.append(np.stack([(x + 0.5 + u * (w - 1)) / width, 1.0 - (y + 0.5 + (1.0 - v) * (h - 1)) / height], -1))
    return atlas, uvs


def _manifold(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, what: str) -> manifold3d.Manifold:
    props = np.ascontiguousarray(np.hstack([vertices, uv]), np.float32)
    mesh = manifold3d.Mesh(vert_properties=props, tri_verts=np.ascontiguousarray(faces, np.uint32))
    mesh.merge()  # weld UV seams by position so the solid is closed
    solid = manifold3d.Manifold(mesh)
    if solid.status() != manifold3d.Error.NoError:
        raise ProceduralMeshError(f"part {what} is not a closed manifold ({solid.status()}); fix its generator")
    return solid


def assemble(parts: list[Part]) -> trimesh.Trimesh:
    """Boolean union of ``parts`` with one atlas texture, xy-centred and resting on z = 0.

    The union (manifold3d, which carries the UVs through as vertex properties) makes composite
    objects one closed surface, so inside/outside tests on the ground truth are exact.
    """
    charts = [chart for part in parts for chart in part.charts]
    atlas, uvs = pack_atlas(charts)
    solids, start = [], 0
    for i, part in enumerate(parts):
        n = len(part.charts)
        surface = merge_surfaces([Surface(s.vertices, s.faces, uv) for (s, _), uv in zip(charts[start:start + n],
                                                                                        uvs[start:start + n])])
        solids.append(_manifold(surface.vertices, surface.faces, surface.uv, str(i)))
        start += n
    union = solids[0] if len(solids) == 1 else manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    out = union.to_mesh()
    props = np.asarray(out.vert_properties, float)
    faces = np.asarray(out.tri_verts, np.int64)
    lo, hi = props[:, :3].min(axis=0), props[:, :3].max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
    positions = np.round(props[:, :3] + shift, POSITION_DIGITS)
    # Where parts cut each other the union can leave needle triangles between two copies of a point a
    # fraction of a micrometre apart; snapped to the grid they are degenerate, and dropping them keeps
    # the welded surface closed (and what an OBJ with POSITION_DIGITS writes reads back identically).
    _, weld = np.unique(positions, axis=0, return_inverse=True)
    w = weld.reshape(-1)[faces]
    faces = faces[(w[:, 0] != w[:, 1]) & (w[:, 1] != w[:, 2]) & (w[:, 0] != w[:, 2])]
    mesh = trimesh.Trimesh(positions, faces, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=props[:, 3:5], image=as_pil(atlas)))
    mesh.remove_unreferenced_vertices()
    return mesh
