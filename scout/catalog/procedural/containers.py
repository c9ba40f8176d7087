"""Cans, packages (boxes) and bottles: lathe profiles and boxes with printed labels."""

from __future__ import annotations

import numpy as np

from scout.catalog.procedural import textures as tx
from scout.catalog.procedural.shapes import FACE_NAMES, box, lathe
from scout.catalog.procedural.surface import Part, Surface, lathe_texels, profile_v, rigid

PIXELS_PER_METRE = 2400.0


def arc(center: tuple[float, float], radius: float, start_deg: float, end_deg: float, n: int = 6) -> np.ndarray:
    """Points of a circular arc in the (r, z) plane, for fillets and rims of lathe profiles."""
    t = np.radians(np.linspace(start_deg, end_deg, n))
    return np.stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)], -1)


def image_size(profile: np.ndarray, radius: float) -> tuple[int, int]:
    """(height, width) of a lathe texture at about PIXELS_PER_METRE, width around, height along."""
    length = float(np.sum(np.linalg.norm(np.diff(profile, axis=0), axis=1)))
    width = int(np.clip(2 * np.pi * radius * PIXELS_PER_METRE, 256, 1024))
    return int(np.clip(length * PIXELS_PER_METRE, 128, 1024)), width


def paste_rows(image: np.ndarray, patch: np.ndarray, v_lo: float, v_hi: float) -> np.ndarray:
    """``image`` with the rows for v in [v_lo, v_hi] replaced by ``patch`` (resampled to fit)."""
    h, w = image.shape[:2]
    r0, r1 = int(round((1.0 - v_hi) * h)), int(round((1.0 - v_lo) * h))
    if r1 > r0:
        out = image.copy()
        out[r0:r1] = np.asarray(tx.as_pil(patch).resize((w, r1 - r0)))
        return out
    return image


def can_profile(rng: np.random.Generator, style: str) -> tuple[np.ndarray, float, tuple[int, int]]:
    """(r, z) profile of a can, its radius, and the profile indices where the label starts and ends."""
    diameter, height = {"soda": (0.066, 0.122), "tuna": (0.086, 0.042), "soup": (0.068, 0.101),
                        "tall": (0.056, 0.165), "coffee": (0.1, 0.15)}[style]
    r = diameter / 2.0 * rng.uniform(0.93, 1.07)
    h = height * rng.uniform(0.92, 1.08)
    bead = style in ("tuna", "soup", "coffee")  # rolled rims stand proud of the side
    rim = 0.0015 if bead else 0.0
    bottom = [[0.0, 0.004], [0.6 * r, 0.003], *arc((r - 0.003, 0.003), 0.003, -90, 0, 5)]
    side_lo = [[r + rim, 0.004], [r + rim, 0.007], [r, 0.008]] if bead else [[r, 0.006]]
    z = np.linspace(0.012, h - 0.014, 40)
    ribs = 0.0006 * (np.cos(2 * np.pi * z / 0.009) > 0.3) if style == "soup" else 0.0 * z
    side = np.stack([r - ribs, z], -1)
    if style in ("soda", "tall"):  # necked top: the side tapers in to a smaller lid
        top_r = 0.82 * r
        top = [[r, h - 0.012], [0.5 * (r + top_r) + 0.001, h - 0.006], [top_r, h - 0.003],
               *arc((top_r - 0.0012, h - 0.0012), 0.0012, 0, 180, 5), [top_r - 0.003, h - 0.004]]
    else:
        top_r = r
        top = [[r, h - 0.008], [r + rim, h - 0.007], [r + rim, h - 0.002],
               *arc((r + rim - 0.0015, h - 0.0015), 0.0015, 0, 180, 5), [r - 0.003, h - 0.004]]
    profile = np.array([*bottom, *side_lo, *side, *top, [0.0, h - 0.004]])
    label = (len(bottom) + len(side_lo), len(bottom) + len(side_lo) + len(side) - 1)
    return profile, r, label


def make_can(rng: np.random.Generator, variant: int) -> list[Part]:
    """A metal can with a printed side label; style (aspect ratio, rims, ribs, neck) cycles with ``variant``."""
    style = ("soda", "soup", "tuna", "tall", "coffee")[variant % 5]
    profile, radius, (lo, hi) = can_profile(rng, style)
    h, w = image_size(profile, radius)
    image = tx.brushed_metal(rng, w, h, along_rows=True, where=lathe_texels(profile, h, w))
    v = profile_v(profile)
    image = paste_rows(image, tx.printed_label(rng, w, max(8, int((v[hi] - v[lo]) * h))), v[lo], v[hi])
    return [lathe(profile, 96).textured(image)]


PACKAGE_SIZES = {  # (width x, depth y, height z) in metres
    "cereal": (0.19, 0.065, 0.28), "crackers": (0.21, 0.15, 0.055), "gelatin": (0.085, 0.03, 0.07),
    "tea": (0.13, 0.075, 0.075), "pudding": (0.09, 0.035, 0.11), "sugar": (0.1, 0.1, 0.17),
}


def make_package(rng: np.random.Generator, variant: int) -> list[Part]:
    """A printed cardboard box; proportions cycle through household packages with ``variant``."""
    style = tuple(PACKAGE_SIZES)[variant % len(PACKAGE_SIZES)]
    size = np.array(PACKAGE_SIZES[style]) * rng.uniform(0.9, 1.1, 3)
    corner = float(rng.choice([0.0006, 0.002, 0.005]))
    charts = box(tuple(size), 14, corner_radius=corner)
    base, accent = tx.random_color(rng, (0.4, 1.0)), tx.random_color(rng)
    faces = []
    for name in FACE_NAMES:
        extent = {"x": (size[1], size[2]), "y": (size[0], size[2]), "z": (size[0], size[1])}[name[1]]
        w, h = (max(64, int(e * PIXELS_PER_METRE)) for e in extent)
        if name[1] == "z":  # flaps: plain board with print
            image = tx.plastic(rng, w, h, base * 0.9, marks=4)
        else:  # every side gets its own label design in the same colours
            image = tx.printed_label(rng, w, h, base=base, accent=accent if name in ("+y", "-y") else None)
        faces.append((charts[name], image))
    return [Part(tuple(faces)).transformed(rigid(translation=(0.0, 0.0, size[2] / 2.0)))]


def bottle_profile(rng: np.random.Generator, style: str) -> tuple[np.ndarray, float, float, float, tuple[int, int]]:
    """(r, z) profile of a bottle body, its radius, neck radius, neck top z, and the label's profile indices."""
    radius, height, neck_r, neck_len, shoulder = {
        "water": (0.033, 0.21, 0.0135, 0.02, 0.045), "wine": (0.038, 0.3, 0.0135, 0.09, 0.06),
        "sauce": (0.03, 0.17, 0.014, 0.01, 0.05), "jug": (0.055, 0.22, 0.02, 0.02, 0.06),
    }[style]
    s = rng.uniform(0.92, 1.08)
    radius, height, neck_r = radius * s, height * rng.uniform(0.92, 1.08), neck_r * s
    z_shoulder = height - neck_len - shoulder
    fillet = 0.2 * radius
    bottom = [[0.0, 0.003], [radius - fillet, 0.0], *arc((radius - fillet, fillet), fillet, -90, 0, 6)[1:]]
    z = np.linspace(fillet + 0.004, z_shoulder, 36)
    waist = 0.06 * radius * np.sin(np.pi * (z - z[0]) / (z[-1] - z[0])) if style == "sauce" else 0.0 * z
    ribs = 0.0012 * (np.cos(2 * np.pi * z / 0.012) > 0.5) * (z > 0.6 * z_shoulder) if style == "water" else 0.0 * z
    body = np.stack([radius - waist - ribs, z], -1)
    t = np.linspace(0.0, 1.0, 16)[1:]
    ease = 0.5 + 0.5 * np.cos(np.pi * t)
    shoulder_pts = np.stack([neck_r + (radius - neck_r) * ease ** (0.6 if style == "jug" else 1.2),
                             z_shoulder + shoulder * t], -1)
    top = height
    neck = [[neck_r, top - 0.006], *arc((neck_r, top - 0.0045), 0.0015, -90, 90, 6)[1:], [neck_r, top], [0.0, top]]
    profile = np.array([*bottom, *body, *shoulder_pts, *neck])
    label = (len(bottom) + 4, len(bottom) + len(body) - 2)
    return profile, radius, neck_r, top, label


def make_bottle(rng: np.random.Generator, variant: int) -> list[Part]:
    """A bottle with shoulder, neck and screw cap; style (water, wine, sauce, jug) cycles with ``variant``."""
    style = ("water", "wine", "sauce", "jug")[variant % 4]
    profile, radius, neck_r, top, (lo, hi) = bottle_profile(rng, style)
    h, w = image_size(profile, radius)
    glass = tx.random_color(rng, (0.3, 0.9), (0.25, 0.9))
    image = tx.plastic(rng, w, h, glass, marks=3, where=lathe_texels(profile, h, w))
    v = profile_v(profile)
    label_v = (v[lo] + 0.1 * (v[hi] - v[lo]), v[hi] - 0.05 * (v[hi] - v[lo]))
    image = paste_rows(image, tx.printed_label(rng, w, max(8, int((label_v[1] - label_v[0]) * h))), *label_v)
    cap = cap_surface(neck_r * 1.2, 0.018 if style != "wine" else 0.04, top - (0.014 if style != "wine" else 0.035))
    cap_image = tx.plastic(rng, 256, 128, tx.random_color(rng), marks=2, where=lathe_texels(cap.profile, 128, 256))
    return [lathe(profile, 96).textured(image), cap.textured(cap_image)]


def cap_surface(radius: float, height: float, z0: float, knurls: int = 36) -> Surface:
    """A screw cap: a short cylinder with a rounded top edge and knurled side, its base at ``z0``."""
    f = 0.2 * radius
    profile = np.array([[0.0, z0], [radius, z0], [radius, z0 + height - f],
                        *arc((radius - f, z0 + height - f), f, 0, 90, 5)[1:], [0.0, z0 + height]])
    surface = lathe(profile, 144)
    p = surface.vertices
    phi = np.arctan2(p[:, 1], p[:, 0])
    side = (p[:, 2] > z0 + 0.1 * height) & (p[:, 2] < z0 + height - f)
    scale = 1.0 + 0.025 * np.cos(knurls * phi) * side
    return surface.warped(p * np.stack([scale, scale, np.ones_like(scale)], -1))
