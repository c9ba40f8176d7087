"""Closed, UV-unwrapped primitive surfaces: lathe profiles, swept tubes, spheres, boxes and polycubes.

Every surface maps its UV charts without overlap, so one texture image covers it exactly once.
"""

from __future__ import annotations

import numpy as np

from scout.catalog.procedural.surface import Surface, merge_surfaces, profile_v, rigid

_POLE_EPS = 1e-12


def ring_surface(rings: np.ndarray, v: np.ndarray) -> Surface:
    """Surface through ``rings`` (k rings of s+1 points, last = first); rings shrunk to a point are poles.

    u runs around each ring, v along the rings; at a pole only the non-degenerate triangle of each
    quad is kept, so the surface closes there without zero-area faces.
    """
    k, s1 = rings.shape[:2]
    index = np.arange(k * s1).reshape(k, s1)
    pole = np.ptp(rings, axis=1).max(axis=1) < _POLE_EPS
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, 1:], index[1:, :-1]
    upper = np.stack([a, b, c], -1)[~pole[:-1]].reshape(-1, 3)  # loses two corners on ring i
    lower = np.stack([a, c, d], -1)[~pole[1:]].reshape(-1, 3)  # loses two corners on ring i + 1
    uu, vv = np.meshgrid(np.linspace(0.0, 1.0, s1), v)
    return Surface(rings.reshape(-1, 3), np.concatenate([upper, lower]), np.stack([uu, vv], -1).reshape(-1, 2))


def lathe(profile: np.ndarray, segments: int = 64) -> Surface:
    """Surface of revolution about z of a (r, z) profile that starts and ends on the axis (r = 0).

    Walk the profile so the solid lies on its left (bottom centre outwards, up, back in at the top)
    and the faces point outwards. u = azimuth / 2π, v = arc length along the profile.
    """
    profile = np.asarray(profile, float)
    profile = profile[np.r_[True, np.linalg.norm(np.diff(profile, axis=0), axis=1) > 1e-9]]
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    r, z = profile[:, :1], profile[:, 1:]
    rings = np.stack([r * np.cos(phi), r * np.sin(phi), np.repeat(z, len(phi), axis=1)], -1)
    rings[:, -1] = rings[:, 0]  # the seam column is exactly the first one, so the seam welds
    surface = ring_surface(rings, profile_v(profile))
    return Surface(surface.vertices, surface.faces, surface.uv, profile)


def sphere(radius: float, rows: int = 48, segments: int = 96) -> Surface:
    """UV sphere centred at the origin, equirectangular UVs (v = 0 south pole)."""
    theta = np.linspace(np.pi, 0.0, rows + 1)
    profile = np.stack([radius * np.sin(theta), radius * np.cos(theta)], -1)
    profile[[0, -1], 0] = 0.0
    return lathe(profile, segments)


def direction_noise(rng: np.random.Generator, directions: np.ndarray, terms: int = 12,
                    frequency: tuple[float, float] = (1.0, 4.0)) -> np.ndarray:
    """Smooth random field on unit directions (sum of random plane waves), about unit amplitude.

    A function of the 3D direction, so duplicated seam and pole vertices move together.
    """
    axes = rng.standard_normal((terms, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    freq = rng.uniform(*frequency, terms)
    phase = rng.uniform(0.0, 2.0 * np.pi, terms)
    field = np.sin((directions @ axes.T) * freq + phase) / np.sqrt(terms / 2.0)
    return field.sum(axis=1)


def radial_warp(surface: Surface, centre: np.ndarray, scale: np.ndarray) -> Surface:
    """``surface`` with each vertex pushed from ``centre`` by its factor in ``scale`` (1 = unchanged)."""
    return surface.warped(centre + (surface.vertices - centre) * scale[:, None])


def unit_directions(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    offset = points - centre
    return offset / np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-12)


def round_caps(path: np.ndarray, radius: np.ndarray, depth: tuple[float, float], steps: int = 6
               ) -> tuple[np.ndarray, np.ndarray]:
    """``path``/``radius`` extended by elliptic end caps of the given depths, closing the tube in poles."""
    def cap(end: np.ndarray, tangent: np.ndarray, r: float, cap_depth: float) -> tuple[np.ndarray, np.ndarray]:
        alpha = np.linspace(0.0, np.pi / 2.0, steps + 1)[1:]
        return end + np.outer(cap_depth * np.sin(alpha), tangent), r * np.cos(alpha)

    t0 = path[0] - path[1]
    t1 = path[-1] - path[-2]
    p0, r0 = cap(path[0], t0 / np.linalg.norm(t0), radius[0], depth[0])
    p1, r1 = cap(path[-1], t1 / np.linalg.norm(t1), radius[-1], depth[1])
    r0[-1] = r1[-1] = 0.0
    return (np.concatenate([p0[::-1], path, p1]), np.concatenate([r0[::-1], radius, r1]))


def sweep(path: np.ndarray, radius: np.ndarray, section: np.ndarray | None = None, segments: int = 32,
          cap_depth: tuple[float, float] | None = None) -> Surface:
    """Tube along ``path`` (k x 3) with per-point ``radius``, closed by round caps.

    ``section`` (segments+1 x 2, last = first) is the cross-section in the path's normal/binormal
    frame at unit radius (a circle if None), e.g. an ellipse for a flat handle or ridges for a
    banana. Frames are parallel-transported so the tube does not twist. ``cap_depth`` defaults to
    the end radii (hemispherical caps). u runs around the tube, v along it.
    """
    path, radius = np.asarray(path, float), np.asarray(radius, float)
    depth = cap_depth if cap_depth is not None else (radius[0], radius[-1])
    path, radius = round_caps(path, radius, depth)
    if section is None:
        psi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
        section = np.stack([np.cos(psi), np.sin(psi)], -1)
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    seed = np.eye(3)[np.argmin(np.abs(tangents[0]))]
    normal = np.cross(tangents[0], seed)
    normals = np.empty_like(path)
    for i, t in enumerate(tangents):  # parallel transport: project the previous normal
        normal = normal - np.dot(normal, t) * t
        normal /= np.linalg.norm(normal)
        normals[i] = normal
    binormals = np.cross(tangents, normals)
    offsets = section[None, :, :1] * normals[:, None, :] + section[None, :, 1:] * binormals[:, None, :]
    rings = path[:, None, :] + radius[:, None, None] * offsets
    rings[:, -1] = rings[:, 0]
    return ring_surface(rings, profile_v(path))


_FACE_AXES = {  # outward normal -> (u axis, v axis) with u x v = normal, sides read upright from outside
    "+x": ((0, 1, 0), (0, 0, 1)), "-x": ((0, -1, 0), (0, 0, 1)),
    "+y": ((-1, 0, 0), (0, 0, 1)), "-y": ((1, 0, 0), (0, 0, 1)),
    "+z": ((1, 0, 0), (0, 1, 0)), "-z": ((1, 0, 0), (0, -1, 0)),
}
FACE_NAMES = tuple(_FACE_AXES)


def _grid(origin: np.ndarray, du: np.ndarray, dv: np.ndarray, s: np.ndarray, t: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Quad grid over the parallelogram origin + s du + t dv at the parameter samples ``s`` and ``t``."""
    nu, nv = len(s) - 1, len(t) - 1
    s, t = np.meshgrid(s, t, indexing="ij")
    vertices = origin + s[..., None] * du + t[..., None] * dv
    index = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return vertices.reshape(-1, 3), faces


def polycube(cells: list[tuple[int, int, int]], cell_size: np.ndarray, subdiv: int = 4,
             axis_params: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> dict[str, Surface]:
    """The outer surface of a set of grid cells, as one planar-projection chart per face direction.

    Only faces between a filled and an empty cell are emitted, so the surface is closed. Each
    chart's UV is the projection onto that direction's (u, v) axes over the whole shape's extent:
    faces of one direction do not overlap for row- and column-convex shapes (boxes, tetrominoes).
    ``axis_params`` (sorted samples of [0, 1] per axis, symmetric) replace the uniform ``subdiv``
    grid of each cell face, e.g. to put rows where edges will be rounded.
    """
    params = axis_params or (np.linspace(0.0, 1.0, subdiv + 1),) * 3
    filled = {tuple(c) for c in cells}
    size = np.asarray(cell_size, float)
    lo = np.min(list(filled), axis=0) * size
    hi = (np.max(list(filled), axis=0) + 1) * size
    charts = {}
    for name, (u_axis, v_axis) in _FACE_AXES.items():
        u_axis, v_axis = np.array(u_axis, float), np.array(v_axis, float)
        axis = int(name[1] == "y") + 2 * int(name[1] == "z")
        sign = 1 if name[0] == "+" else -1
        pieces = []
        for cell in sorted(filled):
            neighbour = list(cell)
            neighbour[axis] += sign
            if tuple(neighbour) in filled:
                continue
            box_lo, box_hi = np.array(cell) * size, (np.array(cell) + 1) * size
            corner = np.where(u_axis + v_axis < 0, box_hi, box_lo)  # start where u and v are smallest
            corner[axis] = box_hi[axis] if sign > 0 else box_lo[axis]
            ui, vi = int(np.argmax(np.abs(u_axis))), int(np.argmax(np.abs(v_axis)))
            vertices, faces = _grid(corner, u_axis * size, v_axis * size, params[ui], params[vi])
            pieces.append(Surface(vertices, faces, np.zeros((len(vertices), 2))))
        chart = merge_surfaces(pieces)
        ext_lo = np.minimum(lo @ u_axis, hi @ u_axis), np.minimum(lo @ v_axis, hi @ v_axis)
        ext_hi = np.maximum(lo @ u_axis, hi @ u_axis), np.maximum(lo @ v_axis, hi @ v_axis)
        uv = np.stack([(chart.vertices @ u_axis - ext_lo[0]) / (ext_hi[0] - ext_lo[0]),
                       (chart.vertices @ v_axis - ext_lo[1]) / (ext_hi[1] - ext_lo[1])], -1)
        charts[name] = Surface(chart.vertices, chart.faces, uv)
    return charts


def box(size: tuple[float, float, float], subdiv: int = 12, corner_radius: float = 0.0) -> dict[str, Surface]:
    """Axis-aligned box centred at the origin, one chart per face, edges rounded by ``corner_radius``."""
    size = np.asarray(size, float)
    params = tuple(_edge_params(length, subdiv, corner_radius) for length in size)
    charts = polycube([(0, 0, 0)], size, axis_params=params)
    charts = {k: s.transformed(rigid(translation=tuple(-size / 2.0))) for k, s in charts.items()}
    if corner_radius > 0.0:
        charts = {k: s.warped(rounded_box_warp(s.vertices, size / 2.0, corner_radius)) for k, s in charts.items()}
    return charts


def _edge_params(length: float, subdiv: int, band: float) -> np.ndarray:
    """Uniform samples of [0, 1] plus extra rows within ``band`` of each end, where rounding bends."""
    samples = np.linspace(0.0, 1.0, subdiv + 1)
    if band > 0.0:
        edge = np.linspace(0.0, min(band / length, 0.5), 5)
        samples = np.concatenate([samples, edge, 1.0 - edge])
    samples = np.unique(np.round(samples, 9))
    return samples


def rounded_box_warp(vertices: np.ndarray, half: np.ndarray, radius: float) -> np.ndarray:
    """Move box-surface points onto the rounded box of the same extents (Minkowski sum of a sphere)."""
    radius = min(radius, float(np.min(half)) * 0.999)
    inner = half - radius
    core = np.clip(vertices, -inner, inner)
    offset = vertices - core
    length = np.linalg.norm(offset, axis=1, keepdims=True)
    return core + radius * offset / np.maximum(length, 1e-12)

