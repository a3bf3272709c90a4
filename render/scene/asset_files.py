"""What the OBJ and PLY readers share: units, texture decoding, the geometry checks, fan triangulation.

Every problem is raised as :class:`render.scene.asset_data.AssetError`:
one line that does not repeat the asset's own file name (the scene loader
writes ``<scene file>: objects[i].file: '<asset>': <message>``); a problem
with the units starts with ``units: `` (it is reported on ``objects[i].units``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import numpy as np

from .asset_data import AssetError, Texture
from .asset_import import UNITS


def units_scale(units: str) -> float:
    """Metres per unit of ``units`` ("m", "cm" or "mm"); anything else is refused."""
    if units not in UNITS:
        raise AssetError(f"units: must be one of {', '.join(UNITS)} (got {units!r})")
    return UNITS[units]


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of values in [0, 1]."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def check_geometry(positions: np.ndarray, what: str = "vertex positions") -> None:
    """Refuse positions that are not finite, or an asset of zero extent (every vertex at one point)."""
    if not np.isfinite(positions).all():
        raise AssetError(f"{what} that are not finite numbers (NaN or infinity)")
    if len(positions) == 0 or not np.ptp(positions, axis=0).any():
        raise AssetError("the asset has zero extent (all its vertices are at one point)")


def fan(polygon_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangulation of polygons stored one after another.

    Parameters
    ----------
    polygon_sizes : ndarray (P,) of int
        Corner count of each polygon (>= 3), corners stored consecutively.

    Returns
    -------
    first, second : ndarray (T, 3) of int
        Corner indices (into the concatenated corner list) of each triangle
        ``(c0, c_k, c_k+1)``, in polygon order; ``second`` is the polygon of each triangle.
    """
    sizes = np.asarray(polygon_sizes, np.int64)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    n_tri = sizes - 2
    poly = np.repeat(np.arange(len(sizes)), n_tri)
    k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    base = start[poly]
    return np.stack([base, base + k + 1, base + k + 2], axis=1), poly


def load_texture(path: Path, what: str, encoding: Literal["srgb", "linear"], channel: Optional[str] = None,
                 wrap: str = "repeat", uv_transform: Optional[np.ndarray] = None) -> Texture:
    """Decode an image file into a :class:`Texture` (Pillow), checked.

    Parameters
    ----------
    path : pathlib.Path
    what : str
        How the message names the map (``"map_Kd 'wood.png'"``).
    encoding : {"srgb", "linear"}
        sRGB for colours (three channels), linear for data.
    channel : {"R", "G", "B", "A", "L", "A|L"} or None
        One channel of the image (a scalar map); ``None``: RGB. "L" is
        Pillow's luminance of a colour image (the grey value of a grey one);
        "A|L" the alpha channel of an image that has one, else "L".
    wrap : {"repeat", "clamp"}
    uv_transform : ndarray (3, 3), optional
        glTF-convention uv to texture uv.
    """
    from PIL import Image, UnidentifiedImageError

    from .assets import image_problem

    if not path.is_file():
        raise AssetError(f"{what}: no such file {path}")
    problem = image_problem(path)
    if problem:
        raise AssetError(f"{what}: {problem}")
    try:
        with Image.open(path) as im:
            im.load()
            data = _channels(im, channel)
    except (UnidentifiedImageError, OSError, ValueError) as e:  # a decoder Pillow has no plugin for, a bad mode
        raise AssetError(f"{what}: cannot be decoded ({e})") from None
    return Texture(data=data, encoding=encoding if data.dtype == np.uint8 else "linear", wrap_u=wrap, wrap_v=wrap,
                   uv_transform=np.eye(3) if uv_transform is None else uv_transform, source=path.name)


def _channels(im, channel: Optional[str]) -> np.ndarray:
    """(H, W, C) texels of a Pillow image: uint8, or float32 in [0, 1] for 16-bit grey images."""
    if channel is None:
        return np.asarray(im.convert("RGB"), np.uint8)
    if im.mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit data (height maps): kept at full precision
        return (np.asarray(im, np.float64) / 65535.0).astype(np.float32)[:, :, None]  # Pillow reads 16-bit PNG as I;16 or I
    if channel == "A|L":
        channel = "A" if "A" in im.getbands() else "L"
    if channel == "L":
        return np.asarray(im.convert("L"), np.uint8)[:, :, None]
    if channel == "A" and "A" not in im.getbands():
        raise ValueError("the image has no alpha channel")
    rgba = im.convert("RGBA")
    return np.asarray(rgba.getchannel(channel), np.uint8)[:, :, None]
