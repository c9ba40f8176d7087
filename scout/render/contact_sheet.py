"""Contact sheets: a labelled grid of images (views, masks, depth maps) for reports and quick checks."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from scout.errors import InvalidInputError

LABEL_HEIGHT = 14  # pixels of caption strip under each tile
SHEET_BACKGROUND = (255, 255, 255)


def _as_rgb(image: np.ndarray, index: int) -> Image.Image:
    """uint8 RGB(A)/grey pass through; bool masks become black/white; other numbers scale 0..max to 0..255."""
    array = np.asarray(image)
    if array.ndim == 3 and array.shape[2] in (3, 4):
        array = array[..., :3]
    elif array.ndim != 2:
        raise InvalidInputError(f"contact_sheet image {index} has shape {array.shape}; use (H,W), (H,W,3) or (H,W,4)")
    if array.dtype == bool:
        array = array.astype(np.uint8) * 255
    elif array.dtype != np.uint8:
        values = np.nan_to_num(array.astype(float), nan=0.0, posinf=0.0, neginf=0.0)
        top = values.max()
        array = (np.clip(values / top, 0.0, 1.0) * 255).astype(np.uint8) if top > 0 else np.zeros(values.shape, np.uint8)
    return Image.fromarray(array).convert("RGB")


def contact_sheet(images: list[np.ndarray], labels: list[str], columns: int = 5, tile: int = 160) -> np.ndarray:
    """uint8 RGB grid: each image fitted into a ``tile`` square (aspect kept), its label drawn beneath."""
    if not images or len(images) != len(labels):
        raise InvalidInputError(f"contact_sheet needs as many labels as images (>= 1); got {len(images)} images "
                                f"and {len(labels)} labels")
    if columns < 1 or tile < 8:
        raise InvalidInputError(f"contact_sheet needs columns >= 1 and tile >= 8, got {columns} and {tile}")
    rows = -(-len(images) // columns)
    sheet = Image.new("RGB", (columns * tile, rows * (tile + LABEL_HEIGHT)), SHEET_BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for index, (image, label) in enumerate(zip(images, labels)):
        picture = _as_rgb(image, index)
        scale = tile / max(picture.width, picture.height)
        picture = picture.resize((max(1, round(picture.width * scale)), max(1, round(picture.height * scale))),
                                 Image.Resampling.LANCZOS)
        left, top = (index % columns) * tile, (index // columns) * (tile + LABEL_HEIGHT)
        sheet.paste(picture, (left + (tile - picture.width) // 2, top + (tile - picture.height) // 2))
        draw.text((left + 2, top + tile + 1), str(label), fill=(0, 0, 0), font=font)
    return np.asarray(sheet)
