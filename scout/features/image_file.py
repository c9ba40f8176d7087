"""Open an image file a caller hands scout (the robot's image, its mask) with a clear error for anything unusable.

A file that is not an image, a truncated one, or one that decodes to more than MAX_IMAGE_PIXELS (a decompression
bomb: a small PNG of 20000 x 20000 pixels needs 400 MB to 1.2 GB decoded) raises InvalidInputError naming the file.
scout checks the size itself from the header, before decoding, rather than lowering PIL's process-wide
``Image.MAX_IMAGE_PIXELS`` (which other readers in the same process, mesh textures among them, rely on).
"""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from scout.errors import InvalidInputError, MissingResourceError

MAX_IMAGE_PIXELS = 64_000_000  # 8000 x 8000: above any robot camera; decoded RGBA that is 256 MB


def open_image(path: str | Path, what: str = "image") -> Image.Image:
    """The decoded image at ``path``; ``what`` names it in errors ("image", "mask")."""
    path = Path(path)
    if not path.is_file():
        raise MissingResourceError(f"{what} file {path} does not exist")
    fix = f"pass a PNG or JPEG {what}"
    try:
        image = Image.open(path)
    except Image.DecompressionBombError as exc:
        raise InvalidInputError(f"{what} {path} is too large to decode ({exc}); {fix} of at most "
                                f"{MAX_IMAGE_PIXELS:,} pixels") from None
    except (OSError, SyntaxError, ValueError) as exc:  # UnidentifiedImageError is an OSError
        raise InvalidInputError(f"{what} {path} is not a readable image ({exc}); {fix}") from None
    width, height = image.size
    if width * height > MAX_IMAGE_PIXELS or width == 0 or height == 0:
        image.close()
        raise InvalidInputError(f"{what} {path} is {width} x {height} pixels, outside 1 to {MAX_IMAGE_PIXELS:,} "
                                f"pixels (a decompression bomb, or not a camera image); {fix}, downscaled if need be")
    try:
        image.load()
    except (OSError, SyntaxError, ValueError, EOFError) as exc:  # truncated or corrupt pixel data
        image.close()
        raise InvalidInputError(f"{what} {path} is damaged or truncated ({exc}); {fix}") from None
    return image
