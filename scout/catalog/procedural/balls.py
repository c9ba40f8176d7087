"""Balls of real sizes: tennis, golf (dimpled), soccer (panelled), baseball, basketball, beach ball.

Patterns are functions of the direction on the sphere, painted into one equirectangular image.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw
from scipy.spatial import cKDTree

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.shapes import radial_warp, sphere, unit_directions
from scout.catalog.procedural.surface import Part, rigid, rotation


def seam_curve(b: float, n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Points and parameters of the tennis/baseball seam: a closed curve splitting the sphere in two."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    a = 1.0 - b
    points = np.stack([a * np.cos(t) + b * np.cos(3 * t), a * np.sin(t) - b * np.sin(3 * t),
                       2.0 * np.sqrt(a * b) * np.sin(2 * t)], -1)
    return points, t


def seam_distance(directions: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Chord distance of each direction to the seam curve, and the curve parameter of the nearest point."""
    points, t = seam_curve(b)
    dist, index = cKDTree(points).query(directions.reshape(-1, 3))
    return dist.reshape(directions.shape[:-1]), t[index].reshape(directions.shape[:-1])


def truncated_icosahedron_centres() -> np.ndarray:
    """Unit directions of the 12 pentagon centres then the 20 hexagon centres of a football."""
    g = (1 + 5 ** 0.5) / 2
    ico = np.array([(0, s1, s2 * g) for s1 in (-1, 1) for s2 in (-1, 1)], float)
    ico = np.concatenate([ico, np.roll(ico, 1, axis=1), np.roll(ico, 2, axis=1)])
    faces = [(i, j, k) for i in range(12) for j in range(i + 1, 12) for k in range(j + 1, 12)
             if all(np.isclose(np.linalg.norm(ico[p] - ico[q]), 2.0) for p, q in ((i, j), (j, k), (i, k)))]
    centres = np.concatenate([ico, np.array([ico[list(f)].mean(axis=0) for f in faces])])
    return centres / np.linalg.norm(centres, axis=1, keepdims=True)


def panel_fields(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each direction: index of the nearest football panel centre, and a seam closeness (0 at seams)."""
    dots = directions.reshape(-1, 3) @ truncated_icosahedron_centres().T
    order = np.argsort(-dots, axis=1)
    first = np.take_along_axis(dots, order[:, :1], 1)[:, 0]
    second = np.take_along_axis(dots, order[:, 1:2], 1)[:, 0]
    shape = directions.shape[:-1]
    return order[:, 0].reshape(shape), (first - second).reshape(shape)


def _print_word(image: np.ndarray, rng: np.random.Generator, color: tuple[int, int, int], size: float) -> np.ndarray:
    pil = Image.fromarray(image)
    h, w = image.shape[:2]
    ImageDraw.Draw(pil).text((rng.uniform(0.1, 0.7) * w, rng.uniform(0.35, 0.6) * h), tx.random_word(rng, (4, 8)),
                             font=tx.font(size * h), fill=color)
    return np.asarray(pil)


def make_tennis(rng: np.random.Generator, variant: int) -> list[Part]:
    """A tennis ball: yellow-green felt with the white curved seam."""
    r = rng.uniform(0.032, 0.0345)
    h, w = 256, 512
    d = tx.sphere_directions(h, w)
    dist, _ = seam_distance(d, rng.uniform(0.25, 0.33))
    felt = np.array([0.8, 0.9, 0.2]) * rng.uniform(0.9, 1.05)
    rgb = tx.mix(tx.fill(felt, h, w), np.array([0.97, 0.97, 0.93]), (dist < 0.05).astype(float))
    rgb = tx.weathered(rng, rgb, 0.1, 0.08, d * r)  # fuzzy felt
    image = _print_word(tx.to_image(rgb), rng, (20, 20, 20), 0.09)
    return [_ball(r, 48, 96, image)]


def make_golf(rng: np.random.Generator, variant: int) -> list[Part]:
    """A golf ball: about 330 spherical dimples pressed into the surface, printed logo."""
    r = 0.02135
    surface = sphere(r, 80, 160)
    n = 330
    k = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / n), np.pi * (1 + 5 ** 0.5) * k
    centres = np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], -1)
    dirs = unit_directions(surface.vertices, np.zeros(3))
    dist, _ = cKDTree(centres).query(dirs)
    radius = 0.9 * np.sqrt(4 * np.pi / n) / 2
    depth = 0.00035 / r
    surface = radial_warp(surface, np.zeros(3), 1.0 - depth * np.clip(1 - (dist / radius) ** 2, 0, 1))
    where = tx.sphere_directions(256, 512) * r
    image = tx.to_image(tx.weathered(rng, tx.fill([0.95, 0.95, 0.93], 256, 512), 0.03, 0.02, where))
    for ink in ((20, 40, 140), (200, 20, 20), (20, 20, 20)):
        image = _print_word(image, rng, ink, 0.08)
    return [Part(((surface.transformed(rigid(translation=(0, 0, r))), image),))]


def make_soccer(rng: np.random.Generator, variant: int) -> list[Part]:
    """A football: pentagon/hexagon panels with grooved seams (truncated icosahedron)."""
    r = rng.uniform(0.095, 0.11)
    h, w = 512, 1024
    d = tx.sphere_directions(h, w)
    panel, seam = panel_fields(d)
    dark = tx.random_color(rng, (0.0, 1.0), (0.05, 0.4))
    rgb = np.where((panel < 12)[..., None], dark, np.array([0.95, 0.95, 0.95]))
    rgb = tx.mix(rgb, np.array([0.3, 0.3, 0.3]), (seam < 0.006).astype(float))
    image = _print_word(tx.to_image(tx.weathered(rng, rgb, 0.06, 0.02, d * r)), rng, (30, 30, 120), 0.06)
    surface = sphere(r, 64, 128)
    _, vertex_seam = panel_fields(unit_directions(surface.vertices, np.zeros(3)))
    surface = radial_warp(surface, np.zeros(3), 1.0 - 0.008 * np.exp(-vertex_seam / 0.004))  # stitched grooves
    return [Part(((surface.transformed(rigid(translation=(0, 0, r))), image),))]


def make_baseball(rng: np.random.Generator, variant: int) -> list[Part]:
    """A baseball: white leather with red stitches either side of the seam."""
    r = rng.uniform(0.036, 0.0375)
    h, w = 384, 768
    d = tx.sphere_directions(h, w)
    dist, t = seam_distance(d, 0.3)
    leather = np.array([0.95, 0.93, 0.86])
    stitch = (dist > 0.03) & (dist < 0.09) & (np.sin(108 * t) > 0.2)
    rgb = tx.mix(tx.fill(leather, h, w), np.array([0.8, 0.78, 0.72]), (dist < 0.02).astype(float))
    rgb = tx.mix(rgb, np.array([0.8, 0.1, 0.1]), stitch.astype(float))
    image = _print_word(tx.to_image(tx.weathered(rng, rgb, 0.08, 0.02, d * r)), rng, (20, 20, 60), 0.07)
    return [_ball(r, 48, 96, image)]


def make_basketball(rng: np.random.Generator, variant: int) -> list[Part]:
    """A mini basketball: pebbled orange with black panel lines."""
    r = rng.uniform(0.085, 0.095)
    h, w = 512, 1024
    d = tx.sphere_directions(h, w)
    lines = (np.abs(d[..., 0]) < 0.012) | (np.abs(d[..., 2]) < 0.012) | (np.abs(np.abs(d[..., 1]) - 0.72) < 0.012)
    orange = np.array([0.85, 0.4, 0.12]) * rng.uniform(0.9, 1.05)
    pebbles = tx.fractal_noise(rng, h, w, beta=0.2)
    rgb = tx.fill(orange, h, w) * (1 - 0.08 * (pebbles > 1.0))[..., None]
    rgb = tx.mix(rgb, np.array([0.08, 0.06, 0.05]), lines.astype(float))
    image = _print_word(tx.to_image(tx.weathered(rng, rgb, 0.06, 0.02, d * r)), rng, (20, 20, 20), 0.06)
    return [_ball(r, 64, 128, image)]


def make_beach(rng: np.random.Generator, variant: int) -> list[Part]:
    """A beach ball: coloured gores alternating with white, white polar caps."""
    r = rng.uniform(0.07, 0.1)
    h, w = 512, 1024
    d = tx.sphere_directions(h, w)
    gores = int(rng.choice([6, 8]))
    phi = np.arctan2(d[..., 1], d[..., 0]) % (2 * np.pi)
    index = (phi / (2 * np.pi) * gores).astype(int)
    colors = np.array([tx.random_color(rng, (0.7, 1.0), (0.8, 1.0), (i / gores, i / gores + 0.1))
                       for i in range(gores)])
    rgb = colors[index]
    rgb[index % 2 == 1] = 0.96
    rgb[np.abs(d[..., 2]) > 0.94] = 0.96
    image = _print_word(tx.to_image(tx.weathered(rng, rgb, 0.05, 0.02, d * r)), rng, (20, 20, 20), 0.07)
    return [_ball(r, 64, 128, image).transformed(rigid(rotation("x", rng.uniform(0, 90))))]


def _ball(radius: float, rows: int, segments: int, image: np.ndarray) -> Part:
    return sphere(radius, rows, segments).transformed(rigid(translation=(0, 0, radius))).textured(image)
