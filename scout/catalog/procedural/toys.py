"""Toys: stacked letter blocks, a toy car, tetromino pieces and a small figure, in printed plastic."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.shapes import FACE_NAMES, lathe, polycube, sphere, sweep
from scout.catalog.procedural.surface import Part, lathe_texels, rigid, rotation
from scout.catalog.procedural.tools import textured_box

TETROMINOES = {  # row- and column-convex pieces, so each face direction's UV chart is one-to-one
    "L": [(0, 0), (1, 0), (2, 0), (2, 1)], "J": [(0, 0), (1, 0), (2, 0), (0, 1)],
    "T": [(0, 0), (1, 0), (2, 0), (1, 1)], "S": [(0, 0), (1, 0), (1, 1), (2, 1)],
    "Z": [(0, 1), (1, 1), (1, 0), (2, 0)], "P": [(0, 0), (1, 0), (0, 1), (1, 1), (0, 2)],
}


def letter_tile(rng: np.random.Generator, width: int, height: int, color: np.ndarray) -> np.ndarray:
    """A block face: colour field, inset frame and one big glyph, with seeded wear."""
    rgb = tx.weathered(rng, tx.fill(color, height, width), 0.06, 0.03)
    image = Image.fromarray(tx.to_image(rgb))
    draw = ImageDraw.Draw(image)
    ink = tuple(int(c) for c in tx.to_image(tx.random_color(rng, (0.6, 1.0), (0.3, 0.8))))
    m = int(0.08 * min(width, height))
    draw.rectangle((m, m, width - m, height - m), outline=ink, width=max(2, m // 2))
    glyph = str(rng.choice(list("ABCDEFGHKLMNPRSTWXYZ2345789")))
    draw.text((width / 2, height / 2), glyph, font=tx.font(0.6 * height), anchor="mm", fill=ink)
    return np.asarray(image)


def make_blocks(rng: np.random.Generator, variant: int) -> list[Part]:
    """Two to four wooden letter blocks stacked with small twists and offsets, smaller towards the top."""
    parts, z = [], 0.0
    size = rng.uniform(0.04, 0.05)
    for _ in range(int(rng.integers(2, 5))):
        color = tx.random_color(rng, (0.4, 0.9), (0.6, 1.0))
        block = textured_box(rng, (size, size, size), 0.003, lambda r, w, h, c=color: letter_tile(r, w, h, c),
                             subdiv=6)
        offset = rng.uniform(-0.15, 0.15, 2) * size
        parts.append(block.transformed(rigid(rotation("z", rng.uniform(-25, 25)),
                                             (offset[0], offset[1], z + size / 2 - 0.0005))))
        z += size - 0.001  # a millimetre of overlap so the stack is one solid
        size *= rng.uniform(0.8, 0.95)
    return parts


def make_car(rng: np.random.Generator, variant: int) -> list[Part]:
    """A toy car: rounded body with racing stripes and a number, a cabin with windows, four tyres."""
    length, width = rng.uniform(0.09, 0.13), rng.uniform(0.04, 0.055)
    wheel_r, body_h = rng.uniform(0.011, 0.015), rng.uniform(0.02, 0.028)
    paint = tx.random_color(rng, (0.7, 1.0), (0.6, 1.0))
    stripe = tx.random_color(rng, (0.0, 0.3), (0.9, 1.0))
    number = str(int(rng.integers(1, 100)))

    def body_painter(r: np.random.Generator, w: int, h: int) -> np.ndarray:
        image = Image.fromarray(tx.stripes(r, w, h, [paint, paint, stripe, paint, paint], 5, vertical=w > h))
        ImageDraw.Draw(image).text((w * r.uniform(0.3, 0.7), h / 2), number, font=tx.font(0.5 * min(w, h) + 4),
                                   anchor="mm", fill=(250, 250, 250))
        return np.asarray(image)

    def cabin_painter(r: np.random.Generator, w: int, h: int) -> np.ndarray:
        image = Image.fromarray(tx.plastic(r, w, h, paint, marks=1))
        ImageDraw.Draw(image).rounded_rectangle((0.12 * w, 0.2 * h, 0.88 * w, 0.8 * h), radius=0.1 * h,
                                                fill=(40, 60, 90))
        return np.asarray(image)

    z_body = wheel_r * 0.9 + body_h / 2
    parts = [textured_box(rng, (length, width, body_h), 0.006, body_painter, (0.0, 0.0, z_body), 10),
             textured_box(rng, (0.5 * length, 0.85 * width, 0.8 * body_h), 0.008, cabin_painter,
                          (-0.08 * length, 0.0, z_body + 0.85 * body_h), 10)]
    tyre = np.array([[0.0, -0.5], [0.75, -0.5], [0.95, -0.45], [1.0, -0.3], [1.0, 0.3], [0.95, 0.45],
                     [0.75, 0.5], [0.0, 0.5]]) * [wheel_r, 0.7 * wheel_r]
    for sx in (-1, 1):
        for sy in (-1, 1):
            wheel = lathe(tyre, 48).transformed(rigid(rotation("x", 90.0),
                                                      (sx * 0.32 * length, sy * (0.5 * width - 0.1 * wheel_r), wheel_r)))
            parts.append(wheel.textured(tx.rubber(rng, 256, 96, where=lathe_texels(tyre, 96, 256))))
    return parts


def make_tetromino(rng: np.random.Generator, variant: int) -> list[Part]:
    """A chunky tetromino (L, J, T, S, Z, P) lying flat, checkered on top and striped on the sides."""
    name = tuple(TETROMINOES)[variant % len(TETROMINOES)]
    cell = rng.uniform(0.025, 0.035)
    thick = cell * rng.uniform(0.7, 1.0)
    charts = polycube([(x, y, 0) for x, y in TETROMINOES[name]], np.array([cell, cell, thick]), 8)
    a, b = tx.random_color(rng, (0.6, 1.0), (0.7, 1.0)), tx.random_color(rng, (0.0, 0.4), (0.8, 1.0))
    lo = np.min([s.vertices.min(axis=0) for s in charts.values()], axis=0)
    hi = np.max([s.vertices.max(axis=0) for s in charts.values()], axis=0)
    ext = hi - lo
    faces = []
    for face in FACE_NAMES:
        axis = face[1]
        if axis == "z":
            w, h = int(ext[0] * 4000), int(ext[1] * 4000)
            image = tx.checker(rng, w, h, (int(round(ext[1] / cell * 2)), int(round(ext[0] / cell * 2))), (a, b))
        else:
            w = int((ext[1] if axis == "x" else ext[0]) * 4000)
            image = tx.stripes(rng, w, 96, [a, b, a * 0.7], int(rng.integers(3, 7)), vertical=True, wobble=0.05)
        faces.append((charts[face], image))
    return [Part(tuple(faces)).transformed(rigid(rotation("z", rng.uniform(0, 360))))]


def face_print(rng: np.random.Generator, width: int, height: int, skin: np.ndarray, hair: np.ndarray,
               radius: float) -> np.ndarray:
    """Equirectangular head texture: skin, hair cap, two eyes and a smile, facing -x (u = 0.5)."""
    rgb = tx.fill(skin, height, width)
    rgb[: int(0.3 * height)] = hair
    where = tx.sphere_directions(height, width) * radius
    image = Image.fromarray(tx.to_image(tx.weathered(rng, rgb, 0.05, 0.02, where)))
    draw = ImageDraw.Draw(image)
    ey, r = 0.45 * height, 0.04 * height
    for ex in (0.44 * width, 0.56 * width):
        draw.ellipse((ex - r, ey - r, ex + r, ey + r), fill=(20, 20, 30))
    draw.arc((0.43 * width, 0.5 * height, 0.57 * width, 0.66 * height), 20, 160, fill=(150, 30, 40), width=3)
    return np.asarray(image)


def make_figure(rng: np.random.Generator, variant: int) -> list[Part]:
    """A small toy figure built from primitives: legs, torso, arms, head and a hat."""
    s = rng.uniform(0.8, 1.2)
    shirt, trousers = tx.random_color(rng, (0.6, 1.0)), tx.random_color(rng, (0.3, 0.9), (0.3, 0.7))
    skin_tone = np.array([0.95, 0.78, 0.62]) * rng.uniform(0.6, 1.0)
    hair = tx.random_color(rng, (0.3, 0.8), (0.1, 0.5))
    leg_h, torso_h, head_r = 0.04 * s, 0.04 * s, 0.014 * s
    parts = []
    for side in (-1, 1):
        t = np.linspace(0.0, 1.0, 10)
        path = np.stack([0.0 * t, side * 0.008 * s + 0.0 * t, 0.004 * s + (leg_h + 0.004 * s) * t], -1)
        leg = sweep(path, np.full(10, 0.0065 * s), segments=20)
        parts.append(leg.textured(tx.plastic(rng, 96, 192, trousers, marks=2)))
        arm_path = np.stack([0.004 * s * np.sin(np.pi * t), side * (0.013 * s + 0.007 * s * t),
                             leg_h + torso_h * (0.9 - 0.75 * t)], -1)
        arm = sweep(arm_path, np.full(10, 0.0045 * s), segments=16)
        parts.append(arm.textured(tx.plastic(rng, 64, 160, shirt, marks=1)))
    torso_profile = np.array([[0.0, 0.0], [0.016, 0.0], [0.018, 0.35], [0.017, 0.8], [0.01, 1.0], [0.0, 1.0]])
    torso_profile = torso_profile * [s, torso_h]
    torso = lathe(torso_profile, 40).transformed(rigid(translation=(0.0, 0.0, leg_h - 0.002 * s)))
    parts.append(torso.textured(tx.stripes(rng, 256, 128, [shirt, shirt * 0.6, np.ones(3) * 0.95],
                                           int(rng.integers(3, 8)), wobble=0.03,
                                           where=lathe_texels(torso_profile, 128, 256))))
    head_z = leg_h + torso_h + 0.8 * head_r
    head = sphere(head_r, 24, 48).transformed(rigid(rotation("z", 180.0), (0.0, 0.0, head_z)))  # face to +x
    parts.append(head.textured(face_print(rng, 256, 128, skin_tone, hair, head_r)))
    brim_r = head_r * rng.uniform(1.1, 1.5)
    hat_profile = np.array([[0.0, 0.0], [brim_r, 0.0], [brim_r, 0.003], [0.8 * head_r, 0.004],
                            [0.75 * head_r, 0.016], [0.0, 0.017]]) * [1.0, s]
    hat = lathe(hat_profile, 48).transformed(rigid(translation=(0.0, 0.0, head_z + 0.55 * head_r)))
    parts.append(hat.textured(tx.plastic(rng, 256, 64, tx.random_color(rng), marks=2,
                                         where=lathe_texels(hat_profile, 64, 256))))
    return parts
