"""Kitchenware: mugs and pitchers with handles, bowls and plates; thick-walled, concave lathe vessels."""

from __future__ import annotations

import numpy as np

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.containers import arc, image_size
from scout.catalog.procedural.shapes import lathe, sweep
from scout.catalog.procedural.surface import Part, Surface, lathe_texels, rigid, rotation


def vessel_profile(outer: np.ndarray, wall: float, floor: float) -> np.ndarray:
    """Closed (r, z) profile of an open vessel from its outer wall (axis → rim), wall and floor thickness.

    The inner wall is the outer one offset inwards along its normals; a half-round lip joins the
    two at the rim, and the inner floor returns to the axis ``floor`` above the outer bottom.
    """
    outer = np.asarray(outer, float)
    tangent = np.gradient(outer, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], -1)  # left of travel = into the material
    inner = outer + wall * normal
    keep = (inner[:, 0] > 0.0) & (inner[:, 1] > outer[0, 1] + floor)
    inner = inner[keep]
    rim = outer[-1] + 0.5 * wall * normal[-1]
    angle = np.degrees(np.arctan2(-normal[-1, 1], -normal[-1, 0]))
    lip = arc(tuple(rim), 0.5 * wall, angle, angle - 180.0, 7)[1:-1]
    floor_z = outer[0, 1] + floor
    return np.array([*outer, *lip, *inner[::-1], [0.0, floor_z]])


def handle(wall_r: tuple[float, float], wall: float, z_lo: float, z_hi: float, reach: float, thickness: float,
           segments: int = 20) -> Surface:
    """A D-shaped handle (on +x) whose ends are sunk into a wall of outer radius ``wall_r`` at z_lo, z_hi.

    The ends meet the wall square and stop inside its ``wall`` thickness, so the union closes
    cleanly without anything poking into the vessel.
    """
    a = np.linspace(-np.pi / 2, np.pi / 2, 40)
    zc, half = 0.5 * (z_lo + z_hi), 0.5 * (z_hi - z_lo)
    s = 0.5 + 0.5 * np.sin(a)
    base = wall_r[0] + (wall_r[1] - wall_r[0]) * s - 0.3 * wall
    path = np.stack([base + reach * np.cos(a) ** 0.7, 0.0 * a, zc + half * np.sin(a)], -1)
    psi = np.linspace(0.0, 2 * np.pi, segments + 1)
    section = np.stack([0.7 * np.cos(psi), np.sin(psi)], -1)  # flatter across the grip
    return sweep(path, np.full(len(a), 0.5 * thickness), section, segments, cap_depth=(0.5 * wall, 0.5 * wall))


def _ceramic(rng: np.random.Generator, profile: np.ndarray, radius: float, color: np.ndarray | None = None
             ) -> np.ndarray:
    h, w = image_size(profile, radius)
    color = tx.random_color(rng, (0.1, 0.8), (0.6, 1.0)) if color is None else color
    lo = rng.uniform(0.2, 0.5)
    return tx.glaze(rng, w, h, color, [(lo, lo + rng.uniform(0.02, 0.06)), (lo + 0.1, lo + 0.13)],
                    lathe_texels(profile, h, w))


def make_mug(rng: np.random.Generator, variant: int) -> list[Part]:
    """A mug: a thick cylinder open at the top (concave) with a handle."""
    r = rng.uniform(0.038, 0.046)
    h = rng.uniform(0.085, 0.105)
    taper = rng.uniform(0.0, 0.006)
    z = np.linspace(0.006, h, 30)
    outer = np.array([[0.0, 0.0], *arc((r - taper - 0.006, 0.006), 0.006, -90, 0, 6)[:-1],
                      *np.stack([r - taper + taper * z / h, z], -1)])
    wall = rng.uniform(0.004, 0.006)
    profile = vessel_profile(outer, wall, 0.007)
    body = lathe(profile, 96).textured(_ceramic(rng, profile, r))
    z_lo, z_hi = 0.2 * h, 0.8 * h
    grip = handle((r - taper + taper * 0.2, r - taper + taper * 0.8), wall, z_lo, z_hi, rng.uniform(0.025, 0.032),
                  0.011)
    return [body, grip.textured(tx.glaze(rng, 128, 384, tx.random_color(rng, (0.1, 0.8), (0.6, 1.0)), []))]


def make_bowl(rng: np.random.Generator, variant: int) -> list[Part]:
    """A bowl on a foot ring: a rounded concave shell."""
    r = rng.uniform(0.065, 0.09)
    h = r * rng.uniform(0.45, 0.65)
    foot = 0.45 * r
    t = np.linspace(0.0, 1.0, 40)[1:]
    curve = np.stack([foot + (r - foot) * np.sin(0.5 * np.pi * t) ** 0.8, 0.006 + (h - 0.006) * t ** 1.6], -1)
    outer = np.array([[0.0, 0.003], [foot - 0.004, 0.003], [foot - 0.003, 0.0], [foot, 0.0], *curve])
    profile = vessel_profile(outer, rng.uniform(0.004, 0.006), 0.008)
    return [lathe(profile, 128).textured(_ceramic(rng, profile, r))]


def make_plate(rng: np.random.Generator, variant: int) -> list[Part]:
    """A plate: a wide flat well with a raised, slightly flared rim."""
    r = rng.uniform(0.09, 0.13)
    well = rng.uniform(0.55, 0.7) * r
    rim_h = rng.uniform(0.014, 0.022)
    t = np.linspace(0.0, 1.0, 30)[1:]
    curve = np.stack([well + (r - well) * t, 0.004 + rim_h * np.sin(0.5 * np.pi * t) ** 1.5], -1)
    outer = np.array([[0.0, 0.002], [0.8 * well, 0.002], [0.82 * well, 0.0], [0.9 * well, 0.0],
                      [well, 0.004], *curve])
    profile = vessel_profile(outer, 0.004, 0.006)
    return [lathe(profile, 128).textured(_ceramic(rng, profile, r, np.array([0.95, 0.94, 0.9])))]


def make_pitcher(rng: np.random.Generator, variant: int) -> list[Part]:
    """A pitcher: bellied body, narrower neck, flared rim pulled out into a spout, and a tall handle."""
    r = rng.uniform(0.05, 0.065)
    h = rng.uniform(0.17, 0.22)
    z = np.linspace(0.008, h, 48)
    s = z / h
    radius = r * (0.85 + 0.2 * np.sin(np.pi * s * 1.1) - 0.25 * np.clip((s - 0.6) / 0.3, 0, 1) ** 2
                  + 0.3 * np.clip((s - 0.88) / 0.12, 0, 1) ** 2)
    outer = np.array([[0.0, 0.0], *arc((radius[0] - 0.008, 0.008), 0.008, -90, 0, 6)[:-1],
                      *np.stack([radius, z], -1)])
    wall = 0.005
    profile = vessel_profile(outer, wall, 0.008)
    body = lathe(profile, 128)
    p = body.vertices
    phi = np.arctan2(p[:, 1], p[:, 0])
    pull = 0.025 * np.exp(-(phi / 0.35) ** 2) * np.clip((p[:, 2] / h - 0.8) / 0.2, 0, 1) ** 2  # spout on +x
    rad = np.hypot(p[:, 0], p[:, 1])
    scale = (rad + pull) / np.maximum(rad, 1e-12)
    body = body.warped(np.stack([p[:, 0] * scale, p[:, 1] * scale, p[:, 2]], -1))
    color = tx.random_color(rng, (0.1, 0.7), (0.5, 1.0))
    image = _ceramic(rng, profile, r, color)
    z_lo, z_hi = 0.35 * h, 0.8 * h
    grip = handle((float(np.interp(z_lo, z, radius)), float(np.interp(z_hi, z, radius))), wall, z_lo, z_hi,
                  rng.uniform(0.03, 0.04), 0.014).transformed(_flip_x())
    parts = [body.textured(image), grip.textured(tx.glaze(rng, 128, 512, color, []))]
    return [p.transformed(rigid(rotation("z", -90.0))) for p in parts]  # spout to -y, handle to +y


def _flip_x() -> np.ndarray:
    """Rotation by 180° about z: puts a +x handle opposite a +x spout."""
    return rigid(rotation("z", 180.0))
