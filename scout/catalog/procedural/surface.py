"""UV-mapped triangle surfaces and the textured parts objects are assembled from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Surface:
    """A closed triangle surface with one (u, v) in [0, 1]² per vertex; seam vertices are duplicated."""

    vertices: np.ndarray  # (n, 3) float64, metres
    faces: np.ndarray  # (m, 3) int64, counter-clockwise seen from outside
    uv: np.ndarray  # (n, 2) float64, v = 0 at the bottom row of the image

    def transformed(self, matrix: np.ndarray) -> "Surface":
        """The surface moved by a 4x4 rigid (or uniformly scaled) transform."""
        vertices = self.vertices @ matrix[:3, :3].T + matrix[:3, 3]
        return Surface(vertices, self.faces, self.uv)

    def warped(self, vertices: np.ndarray) -> "Surface":
        """The same connectivity and UVs on moved vertices (deformations keep the texture attached)."""
        return Surface(np.asarray(vertices, float), self.faces, self.uv)

    def textured(self, image: np.ndarray) -> "Part":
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
