"""Seeded procedural texture images (numpy + PIL): labels, wood, metal, skins, toy prints.

Every image mixes in seeded fractal noise, so no two patches of a surface look alike: photogrammetry
and feature matching need texture that is unique over the object, not a repeated tile.
"""

from __future__ import annotations

import colorsys

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from scipy.ndimage import map_coordinates

_LETTERS = "ABCDEFGHIJKLMNOPRSTUVWZ"


def fractal_noise(rng: np.random.Generator, height: int, width: int, beta: float = 2.0,
                  stretch: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Periodic 1/f^beta noise (zero mean, unit std) by spectral filtering of white noise.

    Periodic in both axes, so it wraps without a seam around a lathe or sphere. ``stretch`` (y, x)
    elongates features, e.g. (8, 1) for grain running down the image.
    """
    white = rng.standard_normal((height, width))
    fy = np.fft.fftfreq(height)[:, None] * stretch[0]
    fx = np.fft.rfftfreq(width)[None, :] * stretch[1]
    freq = np.hypot(fy, fx)
    freq[0, 0] = np.inf
    noise = np.fft.irfft2(np.fft.rfft2(white) * freq ** (-beta / 2.0), s=(height, width))
    return (noise - noise.mean()) / (noise.std() + 1e-12)


def volume_noise(rng: np.random.Generator, where: np.ndarray, beta: float = 2.5, cells: int = 40) -> np.ndarray:
    """1/f^beta noise of 3D space sampled at the texel positions ``where`` (..., 3); zero mean, unit std.

    Painted from surface positions rather than image pixels, blotches stay round where a lathe's
    image columns crowd together at the axis (image-space noise turns into a star there).
    """
    white = rng.standard_normal((cells,) * 3)
    f = [np.fft.fftfreq(cells)] * 2 + [np.fft.rfftfreq(cells)]
    freq = np.sqrt(f[0][:, None, None] ** 2 + f[1][None, :, None] ** 2 + f[2][None, None, :] ** 2)
    freq[0, 0, 0] = np.inf
    volume = np.fft.irfftn(np.fft.rfftn(white) * freq ** (-beta / 2.0), s=white.shape)
    points = where.reshape(-1, 3)
    lo = points.min(axis=0)
    coords = (points - lo) / max(float(np.ptp(points, axis=0).max()), 1e-9) * (cells - 1)
    noise = map_coordinates(volume, coords.T, order=1, mode="grid-wrap").reshape(where.shape[:-1])
    return (noise - noise.mean()) / (noise.std() + 1e-12)


def surface_noise(rng: np.random.Generator, height: int, width: int, beta: float,
                  where: np.ndarray | None = None) -> np.ndarray:
    """Low-frequency noise for an image: over 3D texel positions if given, else over the image plane."""
    return fractal_noise(rng, height, width, beta) if where is None else volume_noise(rng, where, beta)


def random_color(rng: np.random.Generator, saturation: tuple[float, float] = (0.5, 1.0),
                 value: tuple[float, float] = (0.5, 1.0), hue: tuple[float, float] = (0.0, 1.0)) -> np.ndarray:
    """RGB in [0, 1] from a random hue/saturation/value in the given ranges."""
    h = rng.uniform(*hue) % 1.0
    return np.array(colorsys.hsv_to_rgb(h, rng.uniform(*saturation), rng.uniform(*value)))


def to_image(rgb: np.ndarray) -> np.ndarray:
    """Float RGB in [0, 1] to uint8."""
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def fill(color: np.ndarray, height: int, width: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(color, float), (height, width, 3)).copy()


def weathered(rng: np.random.Generator, rgb: np.ndarray, amount: float = 0.08, grain: float = 0.04,
              where: np.ndarray | None = None) -> np.ndarray:
    """``rgb`` shaded by low-frequency blotches and fine grain: the surface-unique signal on every texture.

    ``where`` (H x W x 3 texel positions, optional) paints the blotches in 3D, see volume_noise.
    """
    h, w = rgb.shape[:2]
    blotch = surface_noise(rng, h, w, 2.5, where)
    fine = fractal_noise(rng, h, w, beta=0.8)
    return np.clip(rgb * (1.0 + amount * blotch[..., None]) + grain * fine[..., None], 0.0, 1.0)


def mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per-pixel blend of two colours (or images) by weight ``t`` in [0, 1]."""
    t = np.clip(t, 0.0, 1.0)[..., None]
    return np.asarray(a, float) * (1.0 - t) + np.asarray(b, float) * t


def stamp(rgb: np.ndarray, cy: float, cx: float, radius: float, color: np.ndarray, soft: bool = True) -> None:
    """Paint a round spot (Gaussian if ``soft``, else a hard disc) into ``rgb`` in place, touching only its window."""
    h, w = rgb.shape[:2]
    reach = radius * (3.0 if soft else 1.0)
    y0, y1 = max(0, int(cy - reach)), min(h, int(cy + reach) + 2)
    x0, x1 = max(0, int(cx - reach)), min(w, int(cx + reach) + 2)
    if y1 <= y0 or x1 <= x0:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = ((yy - cy) ** 2 + (xx - cx) ** 2) / (radius * radius)
    weight = np.exp(-d2) if soft else (d2 < 1.0).astype(float)
    rgb[y0:y1, x0:x1] = mix(rgb[y0:y1, x0:x1], color, weight)


def random_word(rng: np.random.Generator, length: tuple[int, int] = (3, 8)) -> str:
    return "".join(rng.choice(list(_LETTERS), size=int(rng.integers(*length))))


def font(size: float) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=max(6, int(size)))


def _ink(color: np.ndarray) -> tuple[int, int, int]:
    return tuple(int(c) for c in to_image(np.asarray(color)))


def _contrast(color: np.ndarray) -> np.ndarray:
    return np.zeros(3) + 0.08 if np.dot(color, [0.3, 0.6, 0.1]) > 0.5 else np.ones(3) * 0.95


def draw_text_lines(draw: ImageDraw.ImageDraw, rng: np.random.Generator, box: tuple[int, int, int, int],
                    color: np.ndarray, size: int) -> None:
    """Fill ``box`` (x0, y0, x1, y1) with lines of random words: the look of small print."""
    x0, y0, x1, y1 = box
    typeface = font(size)
    y = y0
    while y + size < y1:
        line = " ".join(random_word(rng) for _ in range(12)).lower()
        draw.text((x0, y), line, font=typeface, fill=_ink(color))
        y += int(size * 1.5)


def printed_label(rng: np.random.Generator, width: int, height: int, base: np.ndarray | None = None,
                  accent: np.ndarray | None = None) -> np.ndarray:
    """A product label: colour bands, a brand badge with a word, small print, a barcode, marks."""
    base = random_color(rng, (0.3, 0.9), (0.5, 1.0)) if base is None else base
    accent = random_color(rng) if accent is None else accent
    rgb = mix(base, base * 0.75, np.linspace(0, 1, height)[:, None] * np.ones((1, width)))
    for _ in range(int(rng.integers(1, 4))):  # horizontal bands
        y0 = int(rng.uniform(0, 0.9) * height)
        rgb[y0:y0 + int(rng.uniform(0.03, 0.15) * height)] = random_color(rng)
    image = Image.fromarray(to_image(rgb))
    draw = ImageDraw.Draw(image)
    # brand badge
    bw, bh = int(rng.uniform(0.25, 0.45) * width), int(rng.uniform(0.25, 0.45) * height)
    bx, by = int(rng.uniform(0.02, 0.5) * width), int(rng.uniform(0.2, 0.5) * height)
    shape = draw.ellipse if rng.random() < 0.5 else draw.rectangle
    shape((bx, by, bx + bw, by + bh), fill=_ink(accent), outline=_ink(_contrast(accent)), width=3)
    word = random_word(rng, (3, 7))
    typeface = font(min(bh * 0.45, bw * 1.4 / len(word)))
    left, top, right, bottom = draw.textbbox((0, 0), word, font=typeface)
    draw.text((bx + (bw - right + left) / 2 - left, by + (bh - bottom + top) / 2 - top), word,
              font=typeface, fill=_ink(_contrast(accent)))
    # small print beside the badge
    px = bx + bw + int(0.04 * width)
    draw_text_lines(draw, rng, (px, int(0.2 * height), width - 4, int(0.75 * height)), _contrast(base),
                    max(8, height // 28))
    # barcode
    cx, cy = int(rng.uniform(0.6, 0.9) * width), int(0.78 * height)
    draw.rectangle((cx - 4, cy - 4, cx + 64, cy + height // 8 + 4), fill=(250, 250, 250))
    x = cx
    while x < cx + 60:
        w = int(rng.integers(1, 4))
        draw.rectangle((x, cy, x + w - 1, cy + height // 8), fill=(10, 10, 10))
        x += w + int(rng.integers(1, 4))
    # scattered marks
    for _ in range(int(rng.integers(6, 14))):
        r = int(rng.uniform(0.01, 0.04) * min(width, height) + 2)
        mx, my = int(rng.uniform(0, width)), int(rng.uniform(0, height))
        draw.regular_polygon((mx, my, r), int(rng.integers(3, 8)), rotation=float(rng.uniform(0, 360)),
                             fill=_ink(random_color(rng)))
    return to_image(weathered(rng, np.asarray(image, float) / 255.0, 0.05, 0.02))


def brushed_metal(rng: np.random.Generator, width: int, height: int, tint: np.ndarray | None = None,
                  along_rows: bool = False, where: np.ndarray | None = None) -> np.ndarray:
    """Grey metal with fine streaks along the image columns (or rows)."""
    tint = np.array([0.72, 0.73, 0.75]) if tint is None else tint
    stretch = (1.0, 12.0) if along_rows else (12.0, 1.0)
    streak = fractal_noise(rng, height, width, beta=1.5, stretch=stretch)
    rgb = tint * (1.0 + 0.1 * streak[..., None])
    return to_image(weathered(rng, rgb, 0.06, 0.02, where))


def wood_grain(rng: np.random.Generator, width: int, height: int, light: np.ndarray | None = None,
               dark: np.ndarray | None = None) -> np.ndarray:
    """Wood with grain lines running down the image (along v), warped by noise, and a few knots."""
    light = np.array([0.78, 0.58, 0.36]) if light is None else light
    dark = np.array([0.48, 0.3, 0.15]) if dark is None else dark
    x = np.linspace(0.0, 1.0, width)[None, :] * np.ones((height, 1))
    warp = fractal_noise(rng, height, width, beta=3.0, stretch=(4.0, 1.0))
    rings = np.sin(2 * np.pi * (x * rng.uniform(6, 14) + 0.35 * warp)) * 0.5 + 0.5
    rgb = mix(light, dark, rings ** 3)
    for _ in range(int(rng.integers(1, 4))):  # knots
        stamp(rgb, rng.uniform(0, height), rng.uniform(0, width), rng.uniform(3, 10), dark * 0.7)
    return to_image(weathered(rng, rgb, 0.08, 0.02))


def plastic(rng: np.random.Generator, width: int, height: int, color: np.ndarray, marks: int = 6,
            where: np.ndarray | None = None) -> np.ndarray:
    """Moulded plastic: a colour with soft blotches and a few printed marks and words."""
    image = Image.fromarray(to_image(weathered(rng, fill(color, height, width), 0.06, 0.03, where)))
    draw = ImageDraw.Draw(image)
    ink = _contrast(color)
    for _ in range(marks):
        x, y = rng.uniform(0, width), rng.uniform(0, height)
        if rng.random() < 0.5:
            draw.text((x, y), random_word(rng, (2, 5)), font=font(rng.uniform(0.06, 0.14) * height), fill=_ink(ink))
        else:
            r = rng.uniform(0.02, 0.06) * min(width, height) + 2
            draw.ellipse((x - r, y - r, x + r, y + r), outline=_ink(ink), width=2)
    return np.asarray(image)


def rubber(rng: np.random.Generator, width: int, height: int, tread: int = 24,
           where: np.ndarray | None = None) -> np.ndarray:
    """Dark tyre rubber with tread grooves across the rows (v) and a stamped word."""
    v = np.linspace(0, 1, height)[:, None]
    u = np.linspace(0, 1, width)[None, :]
    groove = (np.sin(2 * np.pi * (u * tread + 0.15 * np.sin(2 * np.pi * v * 3))) > 0.6) * (np.abs(v - 0.5) < 0.3)
    rgb = fill([0.12, 0.12, 0.13], height, width) * (1.0 - 0.5 * groove[..., None])
    image = Image.fromarray(to_image(weathered(rng, rgb, 0.2, 0.03, where)))
    ImageDraw.Draw(image).text((rng.uniform(0, width * 0.7), height * 0.05), random_word(rng),
                               font=font(height * 0.12), fill=(90, 90, 95))
    return np.asarray(image)


def checker(rng: np.random.Generator, width: int, height: int, cells: tuple[int, int],
            colors: tuple[np.ndarray, np.ndarray], glyphs: bool = True) -> np.ndarray:
    """Checkerboard (rows, cols) with a different glyph stamped in every cell."""
    rows, cols = cells
    yy, xx = np.mgrid[0:height, 0:width]
    odd = ((yy * rows // height) + (xx * cols // width)) % 2
    rgb = np.where(odd[..., None] == 1, np.asarray(colors[1], float), np.asarray(colors[0], float))
    image = Image.fromarray(to_image(weathered(rng, rgb, 0.06, 0.03)))
    if glyphs:
        draw = ImageDraw.Draw(image)
        ch, cw = height / rows, width / cols
        typeface = font(min(ch, cw) * 0.55)
        for r in range(rows):
            for c in range(cols):
                glyph = str(rng.choice(list(_LETTERS + "0123456789")))
                col = colors[0] if (r + c) % 2 else colors[1]
                draw.text((c * cw + cw * 0.5, r * ch + ch * 0.5), glyph, font=typeface, anchor="mm", fill=_ink(col))
    return np.asarray(image)


def stripes(rng: np.random.Generator, width: int, height: int, colors: list[np.ndarray], count: int,
            vertical: bool = False, wobble: float = 0.0, where: np.ndarray | None = None) -> np.ndarray:
    """Bands of ``colors`` (cycled) across the rows, or the columns if ``vertical``; optionally wavy."""
    yy, xx = np.mgrid[0:height, 0:width] / np.array([height, width])[:, None, None]
    t = xx if vertical else yy
    other = yy if vertical else xx
    t = t + wobble * np.sin(2 * np.pi * (other * 2 + rng.uniform()))
    index = np.floor(t * count).astype(int) % len(colors)
    rgb = np.asarray(colors, float)[index]
    return to_image(weathered(rng, rgb, 0.06, 0.03, where))


def glaze(rng: np.random.Generator, width: int, height: int, color: np.ndarray,
          bands: list[tuple[float, float]], where: np.ndarray | None = None) -> np.ndarray:
    """Glazed ceramic: a colour with speckles and painted bands between the given v ranges, plus dabs."""
    rgb = fill(color, height, width)
    v = 1.0 - (np.arange(height) + 0.5) / height
    for lo, hi in bands:
        rgb[(v >= lo) & (v <= hi)] = random_color(rng, (0.5, 1.0), (0.3, 0.8))
    for _ in range(int(rng.integers(10, 25))):  # painted dabs
        stamp(rgb, rng.uniform(0, height), rng.uniform(0, width), rng.uniform(3, 12), random_color(rng), soft=False)
    speck = rng.random((height, width)) < 0.004
    rgb[speck] *= 0.4
    return to_image(weathered(rng, rgb, 0.06, 0.02, where))


def skin(rng: np.random.Generator, width: int, height: int, colors: list[np.ndarray], pores: float = 0.0,
         streaks: float = 0.0, spots: int = 0, spot_color: np.ndarray | None = None, spot_size: float = 4.0,
         where: np.ndarray | None = None) -> np.ndarray:
    """Fruit skin: mottled blend of ``colors``, optional pores, streaks along v, and spots up to ``spot_size`` px."""
    rgb = fill(colors[0], height, width)
    for color in colors[1:]:
        rgb = mix(rgb, color, 0.5 + 0.5 * surface_noise(rng, height, width, 3.0, where))
    if streaks:
        streak = fractal_noise(rng, height, width, beta=2.0, stretch=(10.0, 1.0))
        rgb *= 1.0 + streaks * streak[..., None]
    if pores:
        pore = fractal_noise(rng, height, width, beta=0.3)
        rgb *= 1.0 - pores * (pore > 1.6)[..., None]
    dark = np.array([0.3, 0.2, 0.08]) if spot_color is None else spot_color
    for _ in range(spots):
        stamp(rgb, rng.uniform(0, height), rng.uniform(0, width), rng.uniform(1.0, spot_size), dark)
    return to_image(weathered(rng, rgb, 0.05, 0.02, where))


def blur_rows(image: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Circular box blur of each image row over ``widths[row]`` pixels (1 = unchanged), wrapping in u."""
    out = image.copy()
    w = image.shape[1]
    for row in np.flatnonzero(widths > 1):
        k = int(min(widths[row], w))
        line = np.concatenate([image[row], image[row]]).astype(float)
        sums = np.cumsum(np.concatenate([np.zeros((1, line.shape[1])), line]), axis=0)
        start = (np.arange(w) - k // 2) % w
        out[row] = ((sums[start + k] - sums[start]) / k + 0.5).astype(np.uint8)
    return out


def sphere_directions(height: int, width: int) -> np.ndarray:
    """Unit direction of every pixel of an equirectangular image (row 0 = north pole, u = azimuth)."""
    theta = (np.arange(height) + 0.5) / height * np.pi
    phi = (np.arange(width) + 0.5) / width * 2.0 * np.pi
    st = np.sin(theta)[:, None]
    return np.stack([st * np.cos(phi)[None, :], st * np.sin(phi)[None, :],
                     np.cos(theta)[:, None] * np.ones((1, width))], -1)


def as_pil(image: np.ndarray) -> Image.Image:
    return Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8), "RGB")
