"""The vertical mirror plane of a partial cloud (Bohg et al., ICRA 2011, "Mind the gap"), shared by the models
that complete the unseen side by symmetry (mirror-complete, convex-hull).

Tabletop objects are mostly mirror-symmetric about a vertical plane. Candidate planes (over orientations, and
offsets from the visible surface's front to past its back) reflect a sample of the observed cloud; a candidate
is penalised for every reflected point that lands in space the camera saw to be empty and rewarded a little for
those that land where it could not see. A coarse grid, then a finer one around the best candidate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scout.reconstruct.contract import ViewInput
from scout.reconstruct.partial_cloud import FREE, OCCLUDED, OUTSIDE, horizontal_view_direction, visibility_labels

SCORE_POINTS = 800  # observed points reflected to score each plane
ORIENTATIONS = 24  # plane normals over 180 degrees
OFFSETS = 16  # plane positions along each normal
OCCLUDED_REWARD = 0.1  # reward per reflected point that lands in unseen space, against 1 per violation


@dataclass(frozen=True)
class MirrorPlane:
    """The plane normal . x = offset (a horizontal unit normal), and the surface tolerance (m) it was judged
    with: the search cannot tell apart reflections closer than that to the observed surface."""

    normal: np.ndarray
    offset: float
    tolerance: float

    def reflect(self, points: np.ndarray) -> np.ndarray:
        return reflect(points, self.normal, self.offset)


def reflect(points: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Mirror images of points in the plane normal . x = offset (normal a unit vector)."""
    return points - 2.0 * (points @ normal - offset)[:, None] * normal


def surface_tolerance(points: np.ndarray) -> float:
    """2% of the cloud's horizontal extent (at least 2 mm): how near the observed surface a point counts as on it."""
    return max(0.02 * float(np.ptp(points[:, :2], axis=0).max()), 0.002)


def _plane_scores(view: ViewInput, sample: np.ndarray, angles: np.ndarray, offsets: np.ndarray,
                  tolerance: float) -> np.ndarray:
    """Score (O, F) of vertical planes (normal angle, offset): the share of reflected points landing in
    seen-empty space, less a small reward for those landing where the camera could not see."""
    normals = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)  # (O, 3)
    distance = (sample @ normals.T).T[:, None, :] - offsets[:, :, None]  # (O, F, N)
    mirrored = sample - 2.0 * distance[..., None] * normals[:, None, None, :]  # (O, F, N, 3)
    labels = visibility_labels(view, mirrored.reshape(-1, 3), tolerance).reshape(distance.shape)
    # the view frames the whole object, so a point landing outside the image is empty space too
    empty = np.mean((labels == FREE) | (labels == OUTSIDE), axis=2)
    return empty - OCCLUDED_REWARD * np.mean(labels == OCCLUDED, axis=2)


def symmetry_plane(view: ViewInput, points: np.ndarray, seed: int = 0) -> MirrorPlane:
    """The vertical plane whose reflection of ``points`` (the view's back-projected cloud) best agrees with what
    the camera saw."""
    sample = points[np.random.default_rng(seed).choice(len(points), min(SCORE_POINTS, len(points)), replace=False)]
    extent = float(np.ptp(points[:, :2], axis=0).max())
    tolerance = surface_tolerance(points)
    toward = horizontal_view_direction(view)
    angle_step = math.pi / ORIENTATIONS
    angles = math.atan2(toward[1], toward[0]) + np.arange(ORIENTATIONS) * angle_step - math.pi / 2
    normals = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    along = sample @ normals.T  # (N, O)
    # offsets from the visible surface's front to a little past its back, along each normal
    offsets = along.min(axis=0)[:, None] + np.linspace(0.0, 1.0, OFFSETS) * (
        np.ptp(along, axis=0)[:, None] + 0.5 * extent)  # (O, F)
    score = _plane_scores(view, sample, angles, offsets, tolerance)
    o, f = np.unravel_index(int(np.argmin(score)), score.shape)
    offset_step = float(offsets[o, 1] - offsets[o, 0])
    fine_angles = angles[o] + np.linspace(-0.5, 0.5, 5) * angle_step
    fine_offsets = np.broadcast_to(offsets[o, f] + np.linspace(-1.0, 1.0, 9) * offset_step, (5, 9))
    fine = _plane_scores(view, sample, fine_angles, fine_offsets, tolerance)
    o, f = np.unravel_index(int(np.argmin(fine)), fine.shape)
    angle = fine_angles[o]
    return MirrorPlane(np.array([math.cos(angle), math.sin(angle), 0.0]), float(fine_offsets[o, f]), tolerance)


def consistent_reflection(view: ViewInput, points: np.ndarray, plane: MirrorPlane) -> np.ndarray:
    """The mirror images of ``points`` that do not land where the camera saw empty space."""
    mirrored = plane.reflect(points)
    labels = visibility_labels(view, mirrored, plane.tolerance)
    return mirrored[(labels != FREE) & (labels != OUTSIDE)]
