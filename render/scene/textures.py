"""Image textures of the scene format read once into :class:`render.scene.asset_data.Texture`.

A texture file is decoded here, without Mitsuba, at its own resolution (no
resampling) and with the transfer function its role asks for; the engine
hands the texels to Mitsuba as they are (:mod:`render.engine.materials`).

Roles
-----
``"colour"``
    3 channels (a grey image is repeated into three; an alpha channel is
    dropped). 8-bit data stay ``uint8`` with their ``encoding`` (default
    sRGB: Mitsuba decodes it on lookup).
``"scalar"``
    1 channel: a grey image, or the ``channel`` ("R", "G", "B", "A") of a
    colour one. 8-bit data stay ``uint8`` with their encoding (default
    linear).
``"normal"``
    3 channels, linear: a tangent-space normal map.
``"height"``
    1 channel, linear: a bump map's height.

16-bit images become float32 (``value / 65535``, sRGB-decoded here by the
IEC 61966-2-1 formula when so encoded); OpenEXR files are float32 linear
radiometric data whatever the encoding says. Images are read by OpenCV
(``IMREAD_UNCHANGED``: no EXIF rotation, 16 bits kept) and OpenEXR.

Decoded textures are cached by (path, size, modification time, role,
encoding, channel): ``render check`` and the render decode each file once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from .asset_data import PrincipledMaterial, Texture

ROLES = ("colour", "scalar", "normal", "height")
_CHANNELS = "RGBA"
_cache: dict = {}


class TextureError(ValueError):
    """An image that cannot serve its role (the message names no file: the caller does)."""


def default_encoding(role: str) -> str:
    """The default encoding of a role: "srgb" for colours, "linear" for data (scalars, normals, heights)."""
    return "srgb" if role == "colour" else "linear"


def read_texture(path: str | Path, role: str, encoding: Optional[str] = None, channel: Optional[str] = None) -> Texture:
    """The texture of ``path`` for ``role`` (cached).

    Parameters
    ----------
    path : str or pathlib.Path
        An image file (PNG, JPEG, TIFF, BMP, TGA, ... or OpenEXR).
    role : {"colour", "scalar", "normal", "height"}
        See the module docstring.
    encoding : {"srgb", "linear"}, optional
        Transfer function of the file's integer data (default
        :func:`default_encoding`); normal maps and heights must be linear.
    channel : {"R", "G", "B", "A"}, optional
        For a scalar or a height: the channel to read from a colour image.

    Returns
    -------
    Texture
        Bilinear, repeating, identity ``uv_transform``, ``source`` the path.

    Raises
    ------
    TextureError
        An image that cannot be decoded, or that does not fit the role.
    """
    if role not in ROLES:
        raise ValueError(f"unknown texture role {role!r}")
    encoding = encoding or default_encoding(role)
    path = Path(path)
    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns, role, encoding, channel)
    if key not in _cache:
        _cache[key] = _read(path, role, encoding, channel)
    return _cache[key]


def texture_problem(path: str | Path, role: str, encoding: Optional[str] = None, channel: Optional[str] = None) -> Optional[str]:
    """What keeps ``path`` from serving ``role`` (``None``: it reads fine)."""
    try:
        read_texture(path, role, encoding, channel)
    except TextureError as e:
        return str(e)
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    return None


def _pixels(path: Path) -> np.ndarray:
    """The file's pixels (H, W, C) in RGB(A) order: uint8, uint16 or float32."""
    if path.suffix.lower() == ".exr":
        import OpenEXR

        try:
            with OpenEXR.File(str(path), separate_channels=True) as f:
                channels = f.channels()
                names = [c for c in ("R", "G", "B", "A") if c in channels] or sorted(channels)[:1]
                return np.stack([np.asarray(channels[c].pixels, np.float32) for c in names], axis=2)
        except Exception as e:  # OpenEXR raises RuntimeError, ValueError, ...
            raise TextureError(f"corrupt or truncated OpenEXR file ({str(e).splitlines()[0] if str(e) else type(e).__name__})")
    import cv2

    log = cv2.utils.logging
    level = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_SILENT)  # OpenCV logs its own decode errors
    try:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    finally:
        log.setLogLevel(level)
    if img is None:
        raise TextureError("not an image OpenCV can decode (corrupt, truncated or of an unknown kind)")
    if img.dtype not in (np.uint8, np.uint16, np.float32):
        raise TextureError(f"{img.dtype} pixels: textures are 8-bit, 16-bit or float")
    if img.ndim == 2:
        return img[:, :, None]
    return img[:, :, [2, 1, 0, 3][: img.shape[2]]] if img.shape[2] >= 3 else img  # BGR(A) -> RGB(A)


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding of values in [0, 1]."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _select(img: np.ndarray, role: str, channel: Optional[str]) -> np.ndarray:
    """The channels ``role`` needs, as a contiguous array."""
    c = img.shape[2]
    if role in ("colour", "normal"):
        if channel is not None:
            raise TextureError(f"a {role} texture takes three channels, not channel {channel!r}")
        if c in (1, 2):  # grey (+ alpha)
            if role == "normal":
                raise TextureError("a normal map needs three channels (it is a grey image)")
            return np.ascontiguousarray(np.repeat(img[:, :, :1], 3, axis=2))
        return np.ascontiguousarray(img[:, :, :3])
    if channel is None:
        if c == 1:
            return img
        raise TextureError(f"a {'colour' if c >= 3 else 'grey + alpha'} image ({c} channels): say which one with channel = \"R\" | \"G\" | \"B\" | \"A\"")
    i = _CHANNELS.index(channel)
    if c in (1, 2):  # grey: R, G and B are the grey, A the alpha
        i = 0 if i < 3 else 1
    if i >= c:
        raise TextureError(f"channel {channel!r}: the image has no alpha channel ({c} channels)")
    return np.ascontiguousarray(img[:, :, i:i + 1])


def _read(path: Path, role: str, encoding: str, channel: Optional[str]) -> Texture:
    if role in ("normal", "height") and encoding != "linear":
        raise TextureError(f"a {role} texture holds linear data: encoding must be \"linear\"")
    img = _pixels(path)
    if not np.all(np.isfinite(img)):
        raise TextureError("texels that are not finite numbers")
    data = _select(img, role, channel)
    if data.dtype == np.uint16:
        data = data.astype(np.float64) / 65535.0
        data = (_srgb_to_linear(data) if encoding == "srgb" else data).astype(np.float32)
    if data.dtype == np.float32:
        encoding = "linear"
        if role == "scalar" and (data.min() < 0.0 or data.max() > 1.0):
            raise TextureError(f"texel values {data.min():g} .. {data.max():g}: a scalar texture holds values in [0, 1]")
    return Texture(data=data, encoding=encoding, source=str(path))


def material_maps(material) -> tuple[Optional[Texture], float, Optional[Texture], float]:
    """A scene material's ``(normal map, its scale, bump map, its scale in metres)`` as textures (None when absent)."""
    n, b = material.normal_map, material.bump_map
    normal = read_texture(n.file, "normal") if n is not None else None
    bump = read_texture(b.file, "height", channel=b.channel) if b is not None else None
    return normal, (n.scale if n is not None else 1.0), bump, (b.scale if b is not None else 1.0)


def principled_material(material) -> PrincipledMaterial:
    """A scene ``type = "principled"`` material as the plain :class:`PrincipledMaterial` every asset reader returns.

    Unset keys keep :class:`PrincipledMaterial`'s defaults; ``ior``, when
    given, becomes ``eta`` (in place of ``specular``); ``two_sided`` becomes
    ``double_sided``.
    """
    def value(key: str, role: str):
        v = getattr(material, key)
        if v is None:
            return None
        if hasattr(v, "file"):
            return read_texture(v.file, role, v.encoding, v.channel)
        return tuple(float(c) for c in v) if isinstance(v, list) else float(v)

    kw = {k: v for k, v in ((k, value(k, "scalar")) for k in ("roughness", "metallic", "anisotropic", "spec_trans",
                                                             "clearcoat", "sheen", "opacity")) if v is not None}
    base = value("base_color", "colour")
    if base is not None:
        kw["base_color"] = base
    if material.specular is not None:
        kw["specular"] = float(material.specular)
    if "ior" in material.model_fields_set:
        kw["eta"] = float(material.ior)
    normal, normal_scale, bump, bump_scale = material_maps(material)
    return PrincipledMaterial(normal_map=normal, normal_scale=normal_scale, bump_map=bump, bump_scale=bump_scale,
                              double_sided=material.two_sided, **kw)
