"""PNG and TIFF writers (Pillow and tifffile), atomic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from .atomic import atomic_path

# the format plugins Pillow loads at its first save (Image.preinit): here, so that importing this
# module while a frame renders (render.prefetch) takes them off the path after the render
Image.preinit()

#: zlib level of every PNG: 3 writes a render's PNG about 3x faster than Pillow's default 6, about 10 % larger
#: (a noisy 256 x 256 frame: 7.6 ms and 94 KB against 25 ms and 86 KB); the pixels are the same
PNG_COMPRESS_LEVEL = 3


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write a uint8 (H, W[, 3]) or uint16 (H, W) array as PNG."""
    image = np.ascontiguousarray(image)
    if image.dtype == np.uint16 and image.ndim == 2:
        pil = Image.fromarray(image)  # mode I;16 (Pillow >= 13 refuses an explicit mode here)
    elif image.dtype == np.uint8:
        pil = Image.fromarray(image)
    else:
        raise ValueError(f"PNG takes uint8 images or uint16 greyscale (got {image.dtype}, {image.shape})")
    with atomic_path(path) as tmp:
        pil.save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)


def write_tiff(path: str | Path, image: np.ndarray, description: str | None = None) -> None:
    """Write an array as an uncompressed TIFF (e.g. the uint16 raw mosaic)."""
    import tifffile  # here, not at the top: a frame without a sensor writes no TIFF and skips its import

    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, np.ascontiguousarray(image), description=description, metadata=None)
