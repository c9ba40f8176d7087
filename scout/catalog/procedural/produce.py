"""Fruit: a banana swept along a curve; apples, oranges, lemons and pears as deformed lathe solids."""

from __future__ import annotations

import numpy as np

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.shapes import direction_noise, lathe, radial_warp, sweep, unit_directions
from scout.catalog.procedural.surface import Part, Surface, lathe_texels, rigid, rotation


def polar_profile(radius_fn, rows: int = 64) -> np.ndarray:
    """(r, z) lathe profile of a star-shaped solid from its radius as a function of polar angle θ.

    θ runs from π (bottom pole) to 0 (top pole); the solid's centre is at z = 0.
    """
    theta = np.linspace(np.pi, 0.0, rows + 1)
    rho = radius_fn(theta)
    profile = np.stack([rho * np.sin(theta), rho * np.cos(theta)], -1)
    profile[[0, -1], 0] = 0.0
    return profile


def dimple(theta: np.ndarray, at: float, depth: float, width: float) -> np.ndarray:
    """Relative inward dent of a polar radius around polar angle ``at``."""
    return depth * np.exp(-((theta - at) / width) ** 2)


def lumpy(rng: np.random.Generator, surface: Surface, amount: float, lobes: float = 0.0) -> Surface:
    """``surface`` (centred at the origin) made irregular by smooth direction noise and optional bottom lobes."""
    centre = np.zeros(3)
    d = unit_directions(surface.vertices, centre)
    scale = 1.0 + amount * direction_noise(rng, d, 10, (1.0, 3.0))
    if lobes:
        phi = np.arctan2(d[:, 1], d[:, 0])
        scale += lobes * np.cos(5 * phi + rng.uniform(0, 2 * np.pi)) * np.clip(-d[:, 2], 0, 1) * (1 - d[:, 2] ** 2)
    return radial_warp(surface, centre, scale)


def stem(rng: np.random.Generator, base: np.ndarray, length: float, radius: float) -> Part:
    """A short curved woody stem rising from ``base``."""
    t = np.linspace(0.0, 1.0, 12)
    bend = rng.uniform(0.2, 0.5) * length
    path = base + np.stack([bend * t ** 2, 0.0 * t, length * t], -1)
    surface = sweep(path, radius * (1.0 - 0.3 * t), segments=12)
    return surface.textured(tx.wood_grain(rng, 64, 64, np.array([0.45, 0.32, 0.16]), np.array([0.25, 0.16, 0.07])))


def make_banana(rng: np.random.Generator, variant: int) -> list[Part]:
    """A banana: a curved, tapered, five-ridged tube lying on its side, with a stem and a dark tip."""
    length = rng.uniform(0.17, 0.22)
    bend = rng.uniform(0.9, 1.4)  # radians of arc
    thick = rng.uniform(0.016, 0.02)
    t = np.linspace(0.0, 1.0, 72)
    a = (t - 0.5) * bend
    rc = length / bend
    path = np.stack([rc * np.sin(a), rc * (1.0 - np.cos(a)), 0.25 * thick * ((t - 0.5) * 2) ** 2], -1)
    body = 0.18 + 0.82 * np.sin(np.pi * np.clip(t / 0.86, 0, 1)) ** 0.55
    neck = 0.3 * (t > 0.8)
    radius = thick * np.maximum(body, neck)
    psi = np.linspace(0.0, 2 * np.pi, 41)
    ridge = 1.0 + 0.06 * np.cos(5 * psi)
    section = np.stack([np.cos(psi) * ridge, np.sin(psi) * ridge], -1)
    section[-1] = section[0]
    surface = sweep(path, radius, section, cap_depth=(0.4 * radius[0], 0.5 * radius[-1]))
    h, w = 768, 256
    yellow = np.array([1.0, 0.86, 0.22]) * rng.uniform(0.95, 1.02)
    image = tx.skin(rng, w, h, [yellow, np.array([0.96, 0.76, 0.12])], streaks=0.05,
                    spots=int(rng.integers(20, 160)), spot_color=np.array([0.35, 0.22, 0.08]))
    v = 1.0 - (np.arange(h) + 0.5) / h
    ends = np.clip(np.maximum((0.03 - v) / 0.03, (v - 0.92) / 0.08), 0, 1)  # dark blossom tip and stem end
    green = np.clip((v - 0.75) / 0.2, 0, 1) * rng.uniform(0.1, 0.5)
    rgb = tx.mix(image / 255.0, np.array([0.45, 0.6, 0.2]), green[:, None] * np.ones((1, w)))
    rgb = tx.mix(rgb, np.array([0.3, 0.22, 0.1]), ends[:, None] * np.ones((1, w)))
    return [surface.textured(tx.to_image(rgb))]


SKIN_SIZE = (256, 512)  # (height, width) of a round fruit's skin image


def _round_fruit(rng: np.random.Generator, profile: np.ndarray, radius: float, paint, wobble: float,
                 lobes: float = 0.0, stem_len: float = 0.0) -> list[Part]:
    """A lathe fruit from its profile, made lumpy, with ``paint(where)`` as skin and an optional stem."""
    surface = lumpy(rng, lathe(profile, 80), wobble, lobes)
    parts = [surface.textured(paint(lathe_texels(profile, *SKIN_SIZE)))]
    if stem_len:
        top = surface.vertices[np.argmax(surface.vertices[:, 2] * (np.hypot(*surface.vertices[:, :2].T) < 1e-9))]
        parts.append(stem(rng, top - [0, 0, 0.004], stem_len, 0.0018 * radius / 0.04))
    return parts


def make_apple(rng: np.random.Generator, variant: int) -> list[Part]:
    """An apple: wider at the top, dimpled at both poles, irregular, with a stem and striped red/green skin."""
    r = rng.uniform(0.035, 0.045)

    def radius_fn(theta: np.ndarray) -> np.ndarray:
        return r * (1 + 0.07 * np.cos(theta)) * (1 - dimple(theta, 0, 0.2, 0.35) - dimple(theta, np.pi, 0.12, 0.3))

    red = tx.random_color(rng, (0.7, 0.95), (0.55, 0.85), (-0.03, 0.04))
    other = np.array([0.75, 0.78, 0.25]) if rng.random() < 0.6 else red * 0.6

    def paint(where: np.ndarray) -> np.ndarray:
        return tx.skin(rng, SKIN_SIZE[1], SKIN_SIZE[0], [other, red, red * 0.8], streaks=0.12, spots=90,
                       spot_color=0.5 * red + [0.4, 0.38, 0.25], spot_size=1.8, where=where)  # pale lenticels

    return _round_fruit(rng, polar_profile(radius_fn), r, paint, 0.025, lobes=0.03,
                        stem_len=rng.uniform(0.012, 0.02))


def make_orange(rng: np.random.Generator, variant: int) -> list[Part]:
    """An orange (or a grapefruit-sized one): slightly oblate, navel dimple, pitted skin."""
    r = rng.uniform(0.036, 0.05)

    def radius_fn(theta: np.ndarray) -> np.ndarray:
        return r * (1 - 0.05 * np.cos(theta) ** 2) * (1 - dimple(theta, 0, 0.04, 0.15) - dimple(theta, np.pi, 0.03, 0.2))

    orange = np.array([0.95, 0.55, 0.1]) * rng.uniform(0.9, 1.05)

    def paint(where: np.ndarray) -> np.ndarray:
        image = tx.skin(rng, SKIN_SIZE[1], SKIN_SIZE[0], [orange, orange * [1.0, 0.85, 0.6]], pores=0.25, spots=8,
                        spot_color=np.array([0.5, 0.45, 0.15]), where=where)
        image[:6] = (np.asarray(image[:6], float) * [0.6, 0.7, 0.4]).astype(np.uint8)  # green stem scar on top
        return image

    return _round_fruit(rng, polar_profile(radius_fn), r, paint, 0.012)


def make_lemon(rng: np.random.Generator, variant: int) -> list[Part]:
    """A lemon lying on its side: a prolate solid with a nipple at each end and pitted yellow skin."""
    r = rng.uniform(0.026, 0.032)
    a = rng.uniform(1.25, 1.45)

    def radius_fn(theta: np.ndarray) -> np.ndarray:
        ellipse = r * a / np.sqrt((a * np.sin(theta)) ** 2 + np.cos(theta) ** 2)
        return ellipse * (1 + dimple(theta, 0, -0.12, 0.16) + dimple(theta, np.pi, -0.08, 0.14))

    yellow = np.array([1.0, 0.9, 0.2]) * rng.uniform(0.95, 1.02)

    def paint(where: np.ndarray) -> np.ndarray:
        return tx.skin(rng, SKIN_SIZE[1], SKIN_SIZE[0], [yellow, np.array([0.95, 0.84, 0.12])], pores=0.12,
                       spots=10, where=where)

    parts = _round_fruit(rng, polar_profile(radius_fn), r, paint, 0.015)
    return [p.transformed(rigid(rotation("y", 90.0 + rng.uniform(-8, 8)))) for p in parts]


def make_pear(rng: np.random.Generator, variant: int) -> list[Part]:
    """A pear: a wide bulb narrowing to a neck, with a stem and russet-speckled green skin."""
    r = rng.uniform(0.032, 0.04)
    height = r * rng.uniform(2.4, 2.8)
    t = np.linspace(0.0, 1.0, 81)
    radius = r * np.sin(np.pi * t) ** 0.5 * (1 - 0.42 * np.clip((t - 0.4) / 0.4, 0, 1) ** 1.5)
    profile = np.stack([radius, height * t], -1)
    profile[[0, -1], 0] = 0.0
    centre = np.array([0.0, 0.0, 0.45 * height])
    surface = lathe(profile, 80).transformed(rigid(translation=tuple(-centre)))
    surface = lumpy(rng, surface, 0.02)
    green = np.array([0.62, 0.72, 0.22]) * rng.uniform(0.9, 1.1)
    image = tx.skin(rng, 512, 384, [green, np.array([0.8, 0.75, 0.3])], streaks=0.05, spots=80,
                    spot_color=np.array([0.55, 0.4, 0.2]), where=lathe_texels(profile, 384, 512))
    top = surface.vertices[np.argmax(surface.vertices[:, 2])]
    return [surface.textured(image), stem(rng, top - [0, 0, 0.004], rng.uniform(0.015, 0.025), 0.0018)]
