"""UV-mapped triangle surfaces and the textured parts objects are assembled from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scout.catalog.procedural.textures import blur_rows


def profile_v(profile: np.ndarray) -> np.ndarray:
    """Normalised arc length along a 2D profile: the v coordinate a lathe gives each profile point."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(profile, axis=0), axis=1))])
    return arc / arc[-1]


def square_texels(image: np.ndarray, profile: np.ndarray) -> np.ndarray:
    """``image`` blurred around each row by as many pixels as a texel there is narrower than tall.

    On a lathe the image's columns crowd together towards the axis, so plain image noise turns into
    a star of radial streaks at the poles; the blur keeps features about round on the surface.
    """
    h, w = image.shape[:2]
    length = float(np.sum(np.linalg.norm(np.diff(profile, axis=0), axis=1)))
    v_rows = 1.0 - (np.arange(h) + 0.5) / h
    radius = np.interp(v_rows, profile_v(profile), profile[:, 0])
    widths = (length / h) / (2.0 * np.pi * np.maximum(radius, 1e-9) / w)
    return blur_rows(image, np.clip(np.round(widths), 1, w).astype(int))


def lathe_texels(profile: np.ndarray, height: int, width: int) -> np.ndarray:
    """3D position (H x W x 3) of every texel of a lathe's image, for painting noise in space."""
    v_rows = 1.0 - (np.arange(height) + 0.5) / height
    v = profile_v(profile)
    r, z = np.interp(v_rows, v, profile[:, 0]), np.interp(v_rows, v, profile[:, 1])
    phi = (np.arange(width) + 0.5) / width * 2.0 * np.pi
    return np.stack([r[:, None] * np.cos(phi), r[:, None] * np.sin(phi), z[:, None] * np.ones_like(phi)], -1)


@dataclass(frozen=True)
class Surface:
    """A closed triangle surface with one (u, v) in [0, 1]² per vertex; seam vertices are duplicated.

    ``profile`` is the (r, z) profile of a surface of revolution (None otherwise); rigid moves and
    warps keep it, and texturing uses it to keep texels square near the axis.
    """

    vertices: np.ndarray  # (n, 3) float64, metres
    faces: np.ndarray  # (m, 3) int64, counter-clockwise seen from outside
    uv: np.ndarray  # (n, 2) float64, v = 0 at the bottom row of the image
    profile: np.ndarray | None = None

    def transformed(self, matrix: np.ndarray) -> "Surface":
        """The surface moved by a 4x4 rigid transform."""
        vertices = self.vertices @ matrix[:3, :3].T + matrix[:3, 3]
        return Surface(vertices, self.faces, self.uv, self.profile)

    def warped(self, vertices: np.ndarray) -> "Surface":
        """The same connectivity and UVs on moved vertices (deformations keep the texture attached)."""
        return Surface(np.asarray(vertices, float), self.faces, self.uv, self.profile)

    def textured(self, image: np.ndarray) -> "Part":
        if self.profile is not None:
            image = square_texels(image, self.profile)
        return Part(((self, image),))


@dataclass(frozen=True)
class Part:
    """One closed solid made of texture charts: (surface piece, its image H x W x 3 uint8, row 0 = v 1).

    Most parts are a single chart; a box has one chart per face, each with its own print.
    """

    charts: tuple[tuple[Surface, np.ndarray], ...]

    def transformed(self, matrix: np.ndarray) -> "Part":
        return Part(tuple((s.transformed(matrix), image) for s, image in self.charts))


def merge_surfaces(surfaces: list[Surface]) -> Surface:
    """One surface holding all of ``surfaces`` (no welding; charts keep their own UVs)."""
    offsets = np.cumsum([0] + [len(s.vertices) for s in surfaces[:-1]])
    return Surface(np.concatenate([s.vertices for s in surfaces]),
                   np.concatenate([s.faces + o for s, o in zip(surfaces, offsets)]),
                   np.concatenate([s.uv for s in surfaces]))


def rigid(rotation: np.ndarray | None = None, translation: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 from a 3x3 rotation (identity if None) and a translation."""
    matrix = np.eye(4)
    if rotation is not None:
        matrix[:3, :3] = rotation
    matrix[:3, 3] = translation
    return matrix


def rotation(axis: str, degrees: float) -> np.ndarray:
    """3x3 rotation about the x, y or z axis."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]
