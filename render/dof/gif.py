"""The focus pull as an animated GIF (Pillow), each frame captioned with its setting."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.atomic import atomic_path

if TYPE_CHECKING:
    from PIL import Image

#: height of the caption strip under each frame (pixels)
CAPTION_PX = 18


def captioned(picture: np.ndarray, text: str) -> Image.Image:
    """A PIL image: ``picture`` (H, W, 3) uint8 with ``text`` in a black strip below."""
    from PIL import Image, ImageDraw, ImageFont

    h, w = picture.shape[:2]
    im = Image.new("RGB", (w, h + CAPTION_PX), "black")
    im.paste(Image.fromarray(picture), (0, 0))
    ImageDraw.Draw(im).text((4, h + 2), text, fill=(230, 230, 230), font=ImageFont.load_default(size=12))
    return im


def write_gif(path: str | Path, pictures: list[np.ndarray], captions: list[str], frame_ms: int) -> int:
    """Write the frames forth and back (a seamless loop) as a GIF, atomically.

    Parameters
    ----------
    path : path-like
    pictures : list of ndarray (H, W, 3) uint8
    captions : list of str
    frame_ms : int
        Display time of each frame (milliseconds).

    Returns
    -------
    int
        Frames in the file: ``2 n - 2`` for ``n`` pictures.
    """
    ims = [captioned(p, c) for p, c in zip(pictures, captions)]
    ims = ims + ims[-2:0:-1]
    with atomic_path(path) as tmp:
        ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:], duration=frame_ms, loop=0, optimize=True)
    return len(ims)
