"""Hand tools as composites of primitives: hammers, drills, screwdrivers, spatulas (lying or standing)."""

from __future__ import annotations

import numpy as np

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.containers import arc
from scout.catalog.procedural.shapes import FACE_NAMES, box, lathe, sweep
from scout.catalog.procedural.surface import Part, Surface, lathe_texels, profile_v, rigid, rotation


def textured_box(rng: np.random.Generator, size: tuple[float, float, float], corner: float, painter,
                 centre: tuple[float, float, float] = (0.0, 0.0, 0.0), subdiv: int = 8) -> Part:
    """A rounded box at ``centre`` with one image per face from ``painter(rng, width_px, height_px)``."""
    charts = box(size, subdiv, corner)
    extent = {"x": (size[1], size[2]), "y": (size[0], size[2]), "z": (size[0], size[1])}
    faces = []
    for name in FACE_NAMES:
        w, h = (int(np.clip(e * 3000, 32, 512)) for e in extent[name[1]])
        faces.append((charts[name], painter(rng, w, h)))
    return Part(tuple(faces)).transformed(rigid(translation=centre))


def x_lathe(profile: np.ndarray, segments: int = 48) -> Surface:
    """A lathe solid turned to lie along +x (its profile's z becomes x)."""
    return lathe(profile, segments).transformed(rigid(rotation("y", 90.0)))


def make_hammer(rng: np.random.Generator, variant: int) -> list[Part]:
    """A claw hammer lying on its side: oval handle (wood or rubber grip) and a steel head with a claw."""
    length = rng.uniform(0.26, 0.33)
    grip_w, grip_h = rng.uniform(0.018, 0.022), rng.uniform(0.026, 0.032)
    t = np.linspace(0.0, 1.0, 40)
    path = np.stack([length * t, 0.0 * t, 0.0 * t], -1)
    radius = 0.5 * (1.0 - 0.25 * np.sin(np.pi * np.clip((t - 0.35) / 0.6, 0, 1)))
    psi = np.linspace(0.0, 2 * np.pi, 33)
    section = np.stack([grip_w * np.cos(psi), grip_h * np.sin(psi)], -1) / max(grip_w, grip_h)
    handle = sweep(path, radius * max(grip_w, grip_h), section, 32)
    wooden = rng.random() < 0.6
    painter = (lambda r, w, h: tx.wood_grain(r, w, h)) if wooden else (
        lambda r, w, h: tx.plastic(r, w, h, tx.random_color(r, (0.7, 1.0), (0.4, 0.8)), marks=8))
    parts = [handle.textured(painter(rng, 128, 768))]
    head_len, head = rng.uniform(0.1, 0.13), rng.uniform(0.024, 0.03)
    x_head = length  # the handle's rounded end stays inside the head
    parts.append(textured_box(rng, (head, head_len * 0.55, head), 0.003, tx.brushed_metal,
                              (x_head, 0.08 * head_len, 0.0)))
    face_r = 0.44 * head  # inside the head's square section, so the two never touch tangentially
    face = np.array([[0.0, 0.0], [face_r, 0.0], *arc((face_r, 0.003), 0.003, -90, 0, 4)[1:],
                     [face_r + 0.003, 0.022], [0.0, 0.024]])
    striker = lathe(face, 32).transformed(rigid(rotation("x", -90.0), (x_head, 0.3 * head_len, 0.0)))
    parts.append(striker.textured(tx.brushed_metal(rng, 256, 128, where=lathe_texels(face, 128, 256))))
    a = np.linspace(0.0, 1.0, 16)
    claw_path = np.stack([x_head - 0.6 * head * a ** 2, -0.2 * head_len - 0.35 * head_len * a, 0.0 * a], -1)
    claw_section = np.stack([0.45 * np.cos(psi), np.sin(psi)], -1)
    claw = sweep(claw_path, 0.5 * head * (1.0 - 0.75 * a), claw_section, 32)
    parts.append(claw.textured(tx.brushed_metal(rng, 128, 256)))
    return parts


def make_drill(rng: np.random.Generator, variant: int) -> list[Part]:
    """A cordless drill standing on its battery: battery, angled grip, motor body, chuck and bit."""
    color = tx.random_color(rng, (0.7, 1.0), (0.6, 1.0))
    dark = np.array([0.12, 0.12, 0.13])
    shell = lambda r, w, h: tx.plastic(r, w, h, color, marks=5)  # noqa: E731 - a painter for every face
    black = lambda r, w, h: tx.plastic(r, w, h, dark, marks=3)  # noqa: E731
    bw, bd, bh = rng.uniform(0.07, 0.085), rng.uniform(0.055, 0.065), rng.uniform(0.03, 0.04)
    parts = [textured_box(rng, (bw, bd, bh), 0.006, black, (0.0, 0.0, bh / 2))]
    grip_h = rng.uniform(0.1, 0.12)
    grip = textured_box(rng, (0.035, 0.04, grip_h + 0.02), 0.01, shell)
    tilt = rng.uniform(8.0, 18.0)
    parts.append(grip.transformed(rigid(rotation("y", -tilt), (0.005, 0.0, bh + grip_h / 2))))
    body_r, body_l = rng.uniform(0.026, 0.032), rng.uniform(0.15, 0.19)
    z_body = bh + grip_h + body_r * 0.6
    profile = np.array([[0.0, 0.0], *arc((0.6 * body_r, 0.4 * body_r), 0.4 * body_r, -90, 0, 5)[1:],
                        [body_r, 0.6 * body_l], [0.75 * body_r, body_l], [0.0, body_l]])
    x0 = -0.35 * body_l
    body = x_lathe(profile, 48).transformed(rigid(translation=(x0, 0.0, z_body)))
    parts.append(body.textured(tx.plastic(rng, 512, 256, color, marks=10, where=lathe_texels(profile, 256, 512))))
    chuck = np.array([[0.0, 0.0], [0.018, 0.0], [0.018, 0.03], [0.012, 0.045], [0.0, 0.045]])
    chuck_part = x_lathe(chuck, 48).transformed(rigid(translation=(x0 + body_l - 0.005, 0.0, z_body)))
    parts.append(chuck_part.textured(tx.brushed_metal(rng, 256, 128, np.array([0.3, 0.3, 0.32]),
                                                      where=lathe_texels(chuck, 128, 256))))
    bit = np.array([[0.0, 0.0], [0.003, 0.0], [0.003, 0.05], [0.0, 0.056]])
    bit_part = x_lathe(bit, 16).transformed(rigid(translation=(x0 + body_l + 0.035, 0.0, z_body)))
    parts.append(bit_part.textured(tx.brushed_metal(rng, 64, 128)))
    trigger = textured_box(rng, (0.012, 0.014, 0.025), 0.003, black,
                           (0.03 + 0.005, 0.0, bh + grip_h - 0.02))
    parts.append(trigger)
    return parts


def make_screwdriver(rng: np.random.Generator, variant: int) -> list[Part]:
    """A screwdriver lying down: fluted plastic handle, ferrule, steel shaft and a flat tip."""
    handle_r, handle_l = rng.uniform(0.012, 0.016), rng.uniform(0.085, 0.105)
    shaft_r, shaft_l = rng.uniform(0.0025, 0.0035), rng.uniform(0.07, 0.15)
    f = 0.5 * handle_r
    z_handle = np.linspace(f, handle_l, 20)
    bulge = 1.0 + 0.08 * np.sin(np.pi * z_handle / handle_l)
    end = handle_l + 0.012 + shaft_l
    profile = np.array([[0.0, 0.0], *arc((handle_r - f, f), f, -90, 0, 5)[1:-1],
                        *np.stack([handle_r * bulge, z_handle], -1),
                        [0.6 * handle_r, handle_l + 0.006], [0.45 * handle_r, handle_l + 0.01],
                        [shaft_r, handle_l + 0.012], [shaft_r, end - 0.008], [0.0, end]])
    surface = lathe(profile, 64)
    p = surface.vertices
    phi = np.arctan2(p[:, 1], p[:, 0])
    flutes = 1.0 - 0.07 * (np.cos(6 * phi) > 0.2) * (p[:, 2] > 1.5 * f) * (p[:, 2] < handle_l - 0.01)
    tip = np.clip((p[:, 2] - (end - 0.012)) / 0.012, 0, 1)  # flatten the last 12 mm into a blade
    sx, sy = flutes * (1.0 - 0.7 * tip), flutes * (1.0 + 0.6 * tip)
    surface = surface.warped(p * np.stack([sx, sy, np.ones_like(sx)], -1))
    h, w = 768, 256
    where = lathe_texels(profile, h, w)
    metal = tx.brushed_metal(rng, w, h, where=where)
    color = tx.random_color(rng, (0.7, 1.0), (0.5, 0.9))
    grip = tx.stripes(rng, w, h, [color, color * 0.5, np.array([0.1, 0.1, 0.1])], int(rng.integers(3, 7)),
                      vertical=True, wobble=0.02, where=where)
    on_handle = 1.0 - (np.arange(h) + 0.5) / h <= profile_v(profile)[len(profile) - 5]  # rows up to the ferrule
    image = np.where(on_handle[:, None, None], grip, metal)
    return [surface.textured(image).transformed(rigid(rotation("y", 90.0)))]


def make_spatula(rng: np.random.Generator, variant: int) -> list[Part]:
    """A spatula lying on its blade: a thin rounded blade and a handle rising at a slight angle."""
    blade_l, blade_w = rng.uniform(0.08, 0.1), rng.uniform(0.055, 0.075)
    metal = rng.random() < 0.5
    blade_color = tx.random_color(rng, (0.5, 0.9), (0.4, 0.9))
    painter = tx.brushed_metal if metal else (lambda r, w, h: tx.plastic(r, w, h, blade_color, marks=4))
    parts = [textured_box(rng, (blade_l, blade_w, 0.003), 0.0012, painter, (0.0, 0.0, 0.0015), subdiv=10)]
    handle_l = rng.uniform(0.16, 0.2)
    t = np.linspace(0.0, 1.0, 40)
    rise = np.radians(rng.uniform(6.0, 12.0))
    path = np.stack([blade_l / 2 - 0.01 + handle_l * t, 0.0 * t,
                     0.004 + np.tan(rise) * handle_l * np.clip(t - 0.1, 0, 1)], -1)
    radius = 0.0095 * (0.6 + 0.4 * np.clip(t / 0.25, 0, 1))
    psi = np.linspace(0.0, 2 * np.pi, 25)
    section = np.stack([0.55 * np.cos(psi), np.sin(psi)], -1)  # flat: thin across z, wide across y
    handle = sweep(path, radius, section, 24)
    wood = rng.random() < 0.5
    image = tx.wood_grain(rng, 128, 768) if wood else tx.plastic(rng, 128, 768, tx.random_color(rng), marks=6)
    parts.append(handle.textured(image))
    return parts
