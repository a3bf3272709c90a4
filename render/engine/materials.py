"""A plain :class:`render.scene.asset_data.PrincipledMaterial` as Mitsuba dicts: its BSDF and its area emitter.

One function for every route into Mitsuba's ``principled`` BSDF (glTF, OBJ +
MTL, PLY readers and the scene TOML's ``type = "principled"``), so that a
material reaches the renderer the same way whoever read it.

Conventions (checked in tests/engine/test_materials.py and test_normal_maps.py)
-------------------------------------------------------------------------------
* Texture coordinates: Mitsuba's ``bitmap`` reads ``v = 0`` at the image's
  first stored row, as glTF does (``(0, 0)`` the top-left corner, ``v``
  down). A mesh must therefore carry its glTF texture coordinates unchanged,
  and a texture's ``to_uv`` is its ``uv_transform`` with no flip.
* Transfer functions: ``uint8`` sRGB texels are handed to Mitsuba as they
  are with ``raw = False`` (Mitsuba decodes them once, on lookup); linear
  ``uint8`` and ``float32`` texels are taken as they are. Nothing is
  resampled: the texture keeps its resolution, wrap and filter.
* Wrap: Mitsuba's bitmap has one wrap mode for both axes. When ``wrap_u``
  and ``wrap_v`` differ the texture takes the first of ``repeat``,
  ``mirror``, ``clamp`` that either axis asks for: the modes agree for
  coordinates inside [0, 1] (away from the last half texel), and the axis
  that repeats is the one whose coordinates leave it.
* Normal maps: tangent space, glTF/OpenGL convention: red +x along +u, green
  +y towards the top of the image, blue out of the surface; texel ``t``
  stands for the component ``2 t - 1``. glTF's ``scale`` multiplies x and y
  of that vector before it is normalised; since the scale is linear and
  Mitsuba's ``normalmap`` normalises after filtering, the scale is baked into
  the texels (x and y of ``2 t - 1`` scaled, stored as float32, not
  renormalised) and the result equals glTF's
  ``normalize((2 t - 1) * (scale, scale, 1))`` of the filtered texel.
  Mitsuba builds the tangent frame from the parametrisation: +x is
  ``dp/du`` made orthogonal to the shading normal, +y is ``n x (+x)``. On a
  planar, affinely mapped, unmirrored triangle this is glTF's frame
  (tangent along +u, bitangent ``n x t`` with ``w = +1``, pointing up the
  image). It differs from a MikkTSpace vertex tangent where the mapping is
  mirrored (``w = -1``: Mitsuba's green then points down the image) and, on
  curved or unevenly mapped meshes, by the difference between the
  per-triangle ``dp/du`` and the interpolated vertex tangent. Surfaces whose
  whole parametrisation lays images mirrored (the scene format's built-in
  rectangle, disk and cylinder) pass ``flip_green``: green is negated there.
  Mitsuba's microfacet shadowing term for perturbed normals (Estevez 2019)
  is kept (``use_shadowing_function``: 1 for light along the geometric
  normal).
* Bump maps: the surface is displaced along its normal by
  ``bump_scale * h(u, v)`` metres (``h`` the texel value): Mitsuba's
  ``bumpmap`` adds ``scale * dh/du`` to ``dp/du`` (and v likewise), so a
  height ramp of slope ``dh/dx`` per metre tilts the normal by
  ``arctan(scale * dh/dx)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mitsuba as mi
import numpy as np

if TYPE_CHECKING:
    from ..scene.asset_data import PrincipledMaterial, Texture

#: the principled parameters that take a single-channel texture or a number
SCALAR_KEYS = ("roughness", "metallic", "spec_tint", "anisotropic", "sheen", "sheen_tint",
               "clearcoat", "clearcoat_gloss", "spec_trans")
#: priority of wrap modes when a texture's two axes ask for different ones
_WRAP_ORDER = ("repeat", "mirror", "clamp")


def _is_texture(value) -> bool:
    return hasattr(value, "data") and hasattr(value, "uv_transform")


def wrap_mode(tex: Texture) -> str:
    """The one Mitsuba wrap mode for ``tex`` (see the module docstring when ``wrap_u != wrap_v``)."""
    return next(m for m in _WRAP_ORDER if m in (tex.wrap_u, tex.wrap_v))


def _to_uv(tex: Texture) -> mi.ScalarAffineTransform3f:
    """``uv_transform`` as Mitsuba's ``to_uv``: the same matrix, no v flip (module docstring)."""
    m = np.asarray(tex.uv_transform, float)
    return mi.ScalarAffineTransform3f(m.tolist())


def _bitmap(tex: Texture, data: np.ndarray | None = None, *, raw: bool) -> dict:
    """A ``bitmap`` texture dict for ``tex`` (``data`` replaces its texels when given)."""
    data = tex.data if data is None else data
    if data.dtype not in (np.uint8, np.float32):
        raise ValueError(f"{tex.source}: texels must be uint8 or float32, not {data.dtype}")
    bitmap = mi.Bitmap(np.ascontiguousarray(data))
    srgb = data.dtype == np.uint8 and tex.encoding == "srgb"
    if srgb and raw:
        raise ValueError(f"{tex.source}: sRGB texels where linear data is needed")
    bitmap.set_srgb_gamma(bool(srgb))
    return {"type": "bitmap", "bitmap": bitmap, "raw": raw, "filter_type": tex.filter,
            "wrap_mode": wrap_mode(tex), "to_uv": _to_uv(tex)}


def _check_channels(tex: Texture, channels: int, what: str) -> None:
    if tex.channels != channels:
        raise ValueError(f"{tex.source}: {what} needs a {channels}-channel texture, not {tex.channels}")


def colour_value(value, what: str = "colour") -> dict:
    """A colour parameter: ``rgb`` for a constant, a 3-channel ``bitmap`` decoded to linear RGB.

    Colour bitmaps keep ``raw = False`` (a linear one has its sRGB flag
    cleared): Mitsuba's spectral variants refuse raw RGB and upsample a
    non-raw one, the RGB variants take it as it is.
    """
    if _is_texture(value):
        _check_channels(value, 3, what)
        return _bitmap(value, raw=False)
    rgb = [float(value)] * 3 if np.isscalar(value) else [float(c) for c in value]
    return {"type": "rgb", "value": rgb}


def scalar_value(value, what: str = "scalar"):
    """A scalar parameter: the number, or a single-channel ``bitmap`` (raw unless sRGB-encoded)."""
    if _is_texture(value):
        _check_channels(value, 1, what)
        srgb = value.data.dtype == np.uint8 and value.encoding == "srgb"
        return _bitmap(value, raw=not srgb)
    return float(value)


def normal_map_texels(tex: Texture, scale: float, flip_green: bool = False) -> np.ndarray:
    """The texels Mitsuba's ``normalmap`` needs for ``tex`` with glTF's ``scale`` baked in.

    Parameters
    ----------
    tex : Texture
        3 channels, linear (``uint8``: value / 255; or ``float32``).
    scale : float
        glTF's ``normalTexture.scale``.
    flip_green : bool
        Negate y (``t -> 1 - t``): for a surface whose parametrisation lays
        the image mirrored, where ``n x dp/du`` points down the image
        (glTF's ``w = -1``).

    Returns
    -------
    ndarray, shape (H, W, 3)
        ``tex.data`` itself when ``scale == 1`` and no flip; otherwise
        float32 texels ``(s * (2 t - 1) + 1) / 2`` for x and y (blue kept),
        which may leave [0, 1] and are not renormalised (module docstring).
    """
    _check_channels(tex, 3, "a normal map")
    if tex.data.dtype == np.uint8 and tex.encoding == "srgb":
        raise ValueError(f"{tex.source}: a normal map holds linear data, not sRGB")
    if scale == 1.0 and not flip_green:
        return tex.data
    t = tex.data.astype(np.float64) / (255.0 if tex.data.dtype == np.uint8 else 1.0)
    xy = scale * (2.0 * t[:, :, :2] - 1.0)
    if flip_green:
        xy[:, :, 1] *= -1.0
    t[:, :, :2] = (xy + 1.0) / 2.0
    return t.astype(np.float32)


def with_normal_map(bsdf: dict, tex: Texture, scale: float = 1.0, flip_green: bool = False) -> dict:
    """``bsdf`` inside Mitsuba's ``normalmap`` for the glTF-convention map ``tex`` (module docstring; ``flip_green``: :func:`normal_map_texels`)."""
    return {"type": "normalmap", "normalmap": _bitmap(tex, normal_map_texels(tex, scale, flip_green), raw=True), "bsdf": bsdf}


def with_bump_map(bsdf: dict, tex: Texture, scale_m: float) -> dict:
    """``bsdf`` inside Mitsuba's ``bumpmap``: displacement ``scale_m * h`` metres along the normal.

    ``tex`` must be single-channel (a 3-channel one would be read as its
    luminance) and bilinear (a nearest-filtered height has no gradient).
    """
    _check_channels(tex, 1, "a bump map")
    if tex.filter != "bilinear":
        raise ValueError(f"{tex.source}: a bump map must be filtered bilinearly (nearest has no slope)")
    return {"type": "bumpmap", "texture": scalar_value(tex, "a bump map"), "scale": float(scale_m), "bsdf": bsdf}


def _transmissive(mat: PrincipledMaterial) -> bool:
    return _is_texture(mat.spec_trans) or float(mat.spec_trans) > 0.0


def principled_bsdf(mat: PrincipledMaterial, flip_green: bool = False) -> dict:
    """The Mitsuba BSDF dict of ``mat``.

    Nesting, inside out: ``principled``; ``bumpmap``; ``normalmap``;
    ``twosided`` when ``double_sided`` (not around a transmissive material:
    ``principled`` with ``spec_trans`` already answers from both sides, and
    Mitsuba's ``twosided`` refuses transmission); ``mask`` when ``opacity`` is
    a texture or below 1.

    Parameters
    ----------
    mat : PrincipledMaterial
        ``specular`` and ``eta`` must be numbers (Mitsuba's ``principled``
        takes them as floats); ``eta``, when set, replaces ``specular``.
    flip_green : bool
        For a surface whose parametrisation lays images mirrored (the scene
        format's built-in rectangle, disk, cylinder): :func:`normal_map_texels`.
        Meshes with glTF texture coordinates: False.

    Returns
    -------
    dict
        For ``mi.load_dict`` or a shape's ``bsdf``. Meshes must carry glTF
        texture coordinates unchanged (module docstring).

    Raises
    ------
    ValueError
        A texture of the wrong channel count or encoding for its parameter,
        a textured ``specular``.
    """
    if _is_texture(mat.specular):
        raise ValueError(f"{mat.name}: Mitsuba's principled BSDF takes specular as a number, not a texture")
    b = {"type": "principled", "base_color": colour_value(mat.base_color, "base_color")}
    for key in SCALAR_KEYS:
        b[key] = scalar_value(getattr(mat, key), key)
    if mat.eta is not None:
        b["eta"] = float(mat.eta)
    else:
        b["specular"] = float(mat.specular)
    bsdf = b
    if mat.bump_map is not None:
        bsdf = with_bump_map(bsdf, mat.bump_map, mat.bump_scale)
    if mat.normal_map is not None:
        bsdf = with_normal_map(bsdf, mat.normal_map, mat.normal_scale, flip_green)
    if mat.double_sided and not _transmissive(mat):
        bsdf = {"type": "twosided", "bsdf": bsdf}
    if _is_texture(mat.opacity) or float(mat.opacity) < 1.0:
        bsdf = {"type": "mask", "opacity": scalar_value(mat.opacity, "opacity"), "bsdf": bsdf}
    return bsdf


def emitter_of(mat: PrincipledMaterial) -> dict | None:
    """The ``area`` emitter of ``mat.emission`` (radiance, W m^-2 sr^-1), or None when it emits nothing.

    A constant colour gives ``rgb`` radiance, a 3-channel texture a
    ``bitmap`` radiance (decoded to linear RGB as :func:`colour_value` says)
    inside Mitsuba's ``d65`` texture, as Mitsuba does for a constant
    emitter colour: in the spectral variants the texel's upsampled spectrum
    times the D65 illuminant, so that RGB white stays white (a bare bitmap
    would emit an equal-energy spectrum, pink in sRGB); in the RGB variants
    ``d65`` expands to the bitmap itself. Mitsuba's area emitter emits from
    the front side only.
    """
    e = mat.emission
    if e is None or (not _is_texture(e) and not np.any(np.asarray(e, float) > 0.0)):
        return None
    radiance = colour_value(e, "emission")
    if radiance["type"] == "bitmap":
        radiance = {"type": "d65", "nested": radiance}
    return {"type": "area", "radiance": radiance}
