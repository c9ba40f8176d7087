"""``inflate``: the observed depth closed by a back surface inflated from the silhouette.

Silhouette inflation (Igarashi et al., Teddy, SIGGRAPH 1999; Oswald et al., CVPR 2012) gives each
pixel a circular cross-section: across the silhouette through the pixel (the chord along the direction
away from its nearest boundary point), the object is as deep along the ray as that chord is wide, so a
pixel at distance D from one end of a chord of length c is 2 sqrt(D (c - D)) deep. The back surface is the
observed front surface pushed that far along each pixel's ray and stopped at the support plane, and the
two depth images are stitched along the silhouette into a closed shell (the entry and exit images of
Chavan-Dafle et al.'s object shell, 2021, from a geometric prior instead of a network). Strong on tubes and
round things lying or standing (tool handles, markers, bananas, balls, fruit); weak on boxes (rounded into
pillows) and on objects deeper along the view than they are wide (tall cans and bottles seen from above).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.ndimage import distance_transform_edt, gaussian_filter

from scout.reconstruct.contract import ModelKind, ModelSpec, ReconstructionError, ViewInput, ViewpointModel
from scout.reconstruct.partial_cloud import object_mask

GRID = 96  # shell vertices along the silhouette's longer side (pixels are strided to about this)
CHORD_STEP_PX = 0.5  # march step along each pixel's chord
SMOOTHING_PX = 1.5  # Gaussian sigma of the depth prior over the silhouette (chords flip near the medial axis)
JUMP_PX = 4.0  # a shell quad whose front depths differ by more than this many pixel footprints spans an occlusion


def chord_lengths(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns, D (distance to the boundary) and chord length c (pixels) of every mask pixel.

    The chord runs from the pixel's nearest background pixel through the pixel until it leaves the mask.
    """
    distance, nearest = distance_transform_edt(mask, return_indices=True)
    rows, cols = np.nonzero(mask)
    away = np.stack([rows - nearest[0][rows, cols], cols - nearest[1][rows, cols]], axis=1).astype(float)
    away /= np.maximum(np.linalg.norm(away, axis=1), 1e-9)[:, None]
    beyond = np.zeros(len(rows))
    alive = np.ones(len(rows), dtype=bool)
    step, longest = CHORD_STEP_PX, 2.5 * float(distance.max()) + 2.0
    while alive.any() and step < longest:
        r = np.round(rows + step * away[:, 0]).astype(int)
        c = np.round(cols + step * away[:, 1]).astype(int)
        inside = np.zeros(len(rows), dtype=bool)
        ok = (r >= 0) & (r < mask.shape[0]) & (c >= 0) & (c < mask.shape[1])
        inside[ok] = mask[r[ok], c[ok]]
        leaving = alive & ~inside
        beyond[leaving] = step
        alive &= inside
        step += CHORD_STEP_PX
    beyond[alive] = step
    from_edge = distance[rows, cols] - 0.5  # the boundary runs half a pixel outside the edge pixel's centre
    return rows, cols, from_edge, from_edge + beyond - 0.5


def inflated_depth(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns and the circular-section depth (pixels) of every mask pixel, smoothed over the mask."""
    rows, cols, from_edge, chord = chord_lengths(mask)
    depth = np.zeros(mask.shape)
    depth[rows, cols] = 2.0 * np.sqrt(np.clip(from_edge * (chord - from_edge), 0.0, None))
    weight = gaussian_filter(mask.astype(float), SMOOTHING_PX)
    smooth = gaussian_filter(depth, SMOOTHING_PX) / np.maximum(weight, 1e-9)
    return rows, cols, smooth[rows, cols]


def shell_faces(grid_rows: np.ndarray, grid_cols: np.ndarray, front: np.ndarray, jump: np.ndarray) -> np.ndarray:
    """Faces (F, 3) of the closed shell over strided pixels: front quads (indices 0..n-1), the same quads
    reversed on the back (n..2n-1), and walls joining front and back along every boundary edge.

    A quad whose front depths span more than ``jump`` crosses an occlusion and is left out, so each side of
    it is closed by its own wall.
    """
    n = len(grid_rows)
    index = -np.ones((grid_rows.max() + 2, grid_cols.max() + 2), dtype=np.int64)
    index[grid_rows, grid_cols] = np.arange(n)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[:-1, 1:], index[1:, 1:]
    whole = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    a, b, c, d = a[whole], b[whole], c[whole], d[whole]
    cells = np.zeros(whole.shape, dtype=bool)
    cells[whole] = np.ptp(front[np.stack([a, b, c, d], axis=1)], axis=1) <= jump[a]
    cells = _without_pinches(cells)
    a, b, c, d = (corner[cells] for corner in (index[:-1, :-1], index[1:, :-1], index[:-1, 1:], index[1:, 1:]))
    if not len(a):
        raise ReconstructionError("inflate: the silhouette holds no pixel quad to build a surface on")
    front_faces = np.concatenate([np.stack([a, d, b], axis=1), np.stack([a, c, d], axis=1)])
    edges = np.concatenate([front_faces[:, [0, 1]], front_faces[:, [1, 2]], front_faces[:, [2, 0]]])
    _, inverse, counts = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True, return_counts=True)
    u, v = edges[counts[inverse.ravel()] == 1].T
    walls = np.concatenate([np.stack([v, u, u + n], axis=1), np.stack([v, u + n, v + n], axis=1)])
    return np.concatenate([front_faces, front_faces[:, ::-1] + n, walls])


def _without_pinches(cells: np.ndarray) -> np.ndarray:
    """The quad cells less those that touch another cell only at a corner (two diagonal cells of a 2x2
    block, the other two empty): such a shared corner would make the shell non-manifold."""
    cells = cells.copy()
    while True:
        padded = np.pad(cells, 1)
        tl, tr, bl, br = padded[:-1, :-1], padded[:-1, 1:], padded[1:, :-1], padded[1:, 1:]
        pinch = (tl & br & ~tr & ~bl) | (tr & bl & ~tl & ~br)  # per corner of the padded grid
        if not pinch.any():
            return cells
        rows, cols = np.nonzero(pinch)
        # drop the cell above-left of (or above-right of) each pinched corner; repeat until none is left
        cells[rows - 1, np.where(tl[rows, cols] & br[rows, cols], cols - 1, cols)] = False


class InflateModel(ViewpointModel):
    spec = ModelSpec(
        name="inflate", version="1", kind=ModelKind.VIEWPOINT_DEPENDENT,
        inputs=("depth", "mask", "K", "cam_to_world"),  # geometry only: the RGB (and so the lighting) is never read
        declared_costs={"latency_s": 1.5, "gpu_memory_gb": 0.0},  # 512²: 1.1-1.9 CPU s (chord marching)
        timeout_s=60.0,
        description="observed depth closed by a back surface inflated from the silhouette (circular sections)",
    )

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        view.require(self.spec.name, "depth")
        mask = object_mask(view) & (view.depth > 0)
        if mask.sum() < 16:
            raise ReconstructionError(f"inflate: the silhouette has {int(mask.sum())} pixels with depth; too few")
        rows, cols, section_px = inflated_depth(mask)
        front = view.depth[rows, cols].astype(float)
        x = (cols + 0.5 - view.K[0, 2]) / view.K[0, 0]
        y = (rows + 0.5 - view.K[1, 2]) / view.K[1, 1]
        along = section_px / (view.K[0, 0] * np.sqrt(1.0 + x * x + y * y))  # z-depth per metre of ray, per px
        # the section is as wide as the chord at the depth of its centre: front + half of itself
        back = front + along * front / np.clip(1.0 - 0.5 * along, 0.2, None)
        rays = np.stack([x, y, np.ones_like(x)], axis=1) @ view.cam_to_world[:3, :3].T
        eye = view.cam_to_world[:3, 3]
        with np.errstate(divide="ignore"):
            plane = np.where(rays[:, 2] < -1e-9, -eye[2] / rays[:, 2], np.inf)  # z-depth where z_world = 0
        back = np.minimum(back, np.maximum(plane, front))
        stride = max(1, math.ceil((max(np.ptp(rows), np.ptp(cols)) + 1) / GRID))
        keep = (rows % stride == 0) & (cols % stride == 0)
        jump = JUMP_PX * stride * front[keep] / view.K[0, 0]
        faces = shell_faces(rows[keep] // stride, cols[keep] // stride, front[keep], jump)
        vertices = np.concatenate([rays[keep] * depth[keep, None] + eye for depth in (front, back)])
        mesh = trimesh.Trimesh(vertices, faces, process=True)
        if mesh.volume < 0:
            mesh.invert()
        return mesh


def models() -> list[ViewpointModel]:
    return [InflateModel()]
