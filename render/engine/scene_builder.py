"""Turn a :class:`render.scene.description.Scene` into a Mitsuba scene (Mitsuba XML files: :mod:`render.engine.xml_scene`).

Every object becomes exactly one Mitsuba shape whose id is ``obj<N>`` (N its
1-based instance id), loaded with ``optimize=False`` so that Mitsuba does not
merge shapes that share a BSDF: ground truth needs them apart. An asset
(``shape = "asset"``) is the ``instance`` ``obj<N>`` of its own
``shapegroup``, plus world-space meshes ``obj<N>_emitter<k>`` for its
emissive parts (:mod:`render.engine.asset_builder`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mitsuba as mi
import numpy as np

if TYPE_CHECKING:
    from ..scene.description import Object, Scene


def shape_key(instance_id: int) -> str:
    return f"obj{instance_id}"


def _transform(matrix) -> mi.ScalarTransform4f:
    return mi.ScalarTransform4f(np.asarray(matrix, float).tolist())


def _local_scale(obj) -> np.ndarray:
    """Scale that maps Mitsuba's unit shape to the object's own size (before its transform)."""
    if obj.shape == "sphere" or obj.shape == "disk":
        return np.full(3, obj.radius)
    if obj.shape == "box":
        return np.asarray(obj.size, float) / 2.0
    if obj.shape == "rectangle":
        return np.array([obj.size[0] / 2.0, obj.size[1] / 2.0, 1.0])
    if obj.shape in ("chessboard", "charuco", "circles_grid"):
        w, h = obj.board_size_m()
        return np.array([w / 2.0, h / 2.0, 1.0])
    if obj.shape == "cylinder":
        return np.array([obj.radius, obj.radius, obj.length])
    return np.ones(3)


def object_to_world(obj: Object, time_s: float = 0.0) -> np.ndarray:
    """4x4 matrix from Mitsuba's unit shape to the world for ``obj`` at ``time_s``."""
    local = np.diag(np.r_[_local_scale(obj), 1.0])
    return obj.to_world(time_s) @ local


def _texture(tex, extent):
    if isinstance(tex, list):
        return {"type": "rgb", "value": [float(c) for c in tex]}
    if tex.type == "checkerboard":
        # Mitsuba's checkerboard has a period of 1 in uv (two squares); the
        # object's uv square spans `extent` metres, so scale uv by extent / (2 square)
        w, h = extent
        return {"type": "checkerboard", "color0": {"type": "rgb", "value": tex.color0},
                "color1": {"type": "rgb", "value": tex.color1},
                "to_uv": mi.ScalarTransform4f().scale([w / (2 * tex.square_m), h / (2 * tex.square_m), 1.0])}
    if tex.file.lower().endswith(".exr"):  # linear radiometric data, whatever the encoding key says
        return {"type": "bitmap", "bitmap": _exr_bitmap(tex.file), "raw": False}
    if tex.encoding == "linear":
        # not raw=True: the spectral variants refuse raw RGB textures; a bitmap
        # marked linear is taken as it is in RGB and upsampled in spectral
        bitmap = mi.Bitmap(tex.file)
        bitmap.set_srgb_gamma(False)
        return {"type": "bitmap", "bitmap": bitmap, "raw": False}
    return {"type": "bitmap", "filename": tex.file}


#: built-in shapes whose uv parametrisation lays an image mirrored: ``n x dp/du`` (Mitsuba's
#: normal-map +y) points along +v, towards the image's bottom row (on a rectangle the image's
#: top row lies at local y = -1); measured in tests/engine/test_normal_maps.py. A normal map
#: there has its green channel negated, so that +y points to the image's top as glTF says.
MIRRORED_UV_SHAPES = frozenset({"rectangle", "disk", "cylinder"})


def _bsdf(mat, extent, shape: str = "mesh"):
    """The BSDF of a scene material on an object of kind ``shape`` (the normal map's orientation depends on it)."""
    from ..scene.textures import material_maps, principled_material
    from .materials import principled_bsdf, with_bump_map, with_normal_map

    mirrored = shape in MIRRORED_UV_SHAPES
    if mat.type == "principled":
        return principled_bsdf(principled_material(mat), flip_green=mirrored)
    normal, normal_scale, bump, bump_scale = material_maps(mat)
    b = _base_bsdf(mat, extent)
    if bump is not None:
        b = with_bump_map(b, bump, bump_scale)
    if normal is not None:
        b = with_normal_map(b, normal, normal_scale, flip_green=mirrored)
    return {"type": "twosided", "bsdf": b} if mat.two_sided else b


def colour_parameter(mat, field: str = "value") -> str:
    """The ``mi.traverse`` key, below the shape's ``bsdf.``, of a recolourable material's colour.

    ``field`` is ``"value"`` for a constant RGB colour, ``"data"`` for an image's pixels.
    """
    name = {"diffuse": "reflectance", "plastic": "diffuse_reflectance", "principled": "base_color"}[mat.type]
    return bsdf_parameter(mat, name, field)


def bsdf_parameter(mat, name: str, field: str = "value") -> str:
    """The ``mi.traverse`` key, below the shape's ``bsdf.``, of the texture ``name`` of a material's BSDF.

    Follows :func:`_bsdf`'s nesting: ``mask``, ``twosided``, ``normalmap``
    and ``bumpmap`` wrappers each add their nested BSDF's name.
    """
    inner = ""
    if mat.type == "principled":
        # as principled_bsdf decides: an image or a number below 1 (opacity), above 0 (spec_trans)
        opacity, spec_trans = mat.opacity, mat.spec_trans
        inner += "nested_bsdf." if opacity is not None and (hasattr(opacity, "file") or opacity < 1.0) else ""
        transmissive = spec_trans is not None and (hasattr(spec_trans, "file") or spec_trans > 0.0)
        inner += "brdf_0." if mat.two_sided and not transmissive else ""
    elif mat.two_sided:
        inner += "brdf_0."
    inner += "nested_bsdf." * ((mat.normal_map is not None) + (mat.bump_map is not None))
    return f"{inner}{name}.{field}"


def _base_bsdf(mat, extent):
    color = _texture(mat.color, extent) if mat.color is not None else None
    if mat.type == "diffuse":
        b = {"type": "diffuse"}
        if color:
            b["reflectance"] = color
    elif mat.type == "plastic":
        b = {"type": "plastic", "int_ior": mat.ior}
        if color:
            b["diffuse_reflectance"] = color
    elif mat.type == "conductor":
        b = {"type": "conductor", "material": mat.metal}
    elif mat.type == "rough_conductor":
        b = {"type": "roughconductor", "material": mat.metal, "alpha": mat.ggx_alpha, "distribution": "ggx"}
    else:
        b = {"type": "dielectric", "int_ior": mat.ior, "ext_ior": 1.000277}
    return b


def _object_extent(obj):
    """Width and height (metres) that the shape's uv square spans."""
    if obj.shape == "rectangle":
        return obj.rectangle_size_m()
    s = obj.scale_vector()
    if obj.shape in ("sphere", "cylinder"):  # uv wraps the circumference and the height
        r = obj.radius * s[0]
        return 2 * np.pi * r, (np.pi * r if obj.shape == "sphere" else obj.length * s[2])
    if obj.shape == "disk":
        return 2 * obj.radius * s[0], 2 * obj.radius * s[1]
    if obj.shape == "box":  # every face spans [0, 1] in uv
        return obj.size[0] * s[0], obj.size[1] * s[1]
    return 1.0, 1.0


def _chessboard_bsdf(obj):
    """A nearest-neighbour bitmap with one texel per square, white border."""
    cols, rows = obj.inner_corners
    b = obj.border_squares
    nx, ny = cols + 1 + 2 * b, rows + 1 + 2 * b
    j, i = np.mgrid[0:ny, 0:nx]
    img = np.where((i + j) % 2 == 0, 0.04, 0.85).astype(np.float32)
    inner = (i >= b) & (i < nx - b) & (j >= b) & (j < ny - b)
    img = np.where(inner, img, 0.85).astype(np.float32)
    # one channel: a grey reflectance in RGB and spectral variants alike (the
    # spectral ones refuse a raw three-channel bitmap)
    return {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": mi.Bitmap(img[:, :, None]), "filter_type": "nearest", "raw": True}}


def _printed_bsdf(obj):
    """A ChArUco board or circles grid: its black-and-white print (:func:`render.scene.boards.texture`).

    A nearest-neighbour bitmap: the texels' edges fall exactly on the
    pattern's edges (or corners on circle centres), so the board's
    coordinates are exact. Mitsuba's rectangle maps local y = -1 to v = 0,
    the bitmap's first row: the print's rows are stored bottom row first so
    that its top edge is at local +y.
    """
    from ..scene.boards import texture

    img = np.ascontiguousarray(texture(obj)[::-1, :, None])
    return {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": mi.Bitmap(img), "filter_type": "nearest", "raw": True}}


def _shape(obj):
    kind = {"sphere": "sphere", "box": "cube", "rectangle": "rectangle", "disk": "disk",
            "cylinder": "cylinder", "chessboard": "rectangle", "charuco": "rectangle", "circles_grid": "rectangle"}.get(obj.shape)
    if obj.shape == "mesh":
        kind = "obj" if obj.file.lower().endswith(".obj") else "ply"
        return {"type": kind, "filename": obj.file}
    return {"type": kind}


def build_dict(scene: Scene, own: dict | None = None, bsdfs: dict | None = None, frames: dict | None = None) -> dict:
    """Mitsuba dict (without sensor and integrator) for our scene description.

    Parameters
    ----------
    scene : render.scene.description.Scene
    own : dict of int -> dict, optional
        Asset objects (instance id) with materials of their own, set per
        frame: field -> load-time value (:func:`render.engine.asset_builder.add_asset`; ``base_color.file``: an image file).
    bsdfs : dict, optional
        Filled with instance id -> the BSDF objects of each object of ``own``.
    frames : dict, optional
        Filled with the asset-frame arrays of every asset's world-space part
        (:func:`render.engine.asset_builder.add_asset`).
    """
    d = {"type": "scene"}
    shared = {}  # an asset file's shapegroup, instanced by every object of it (same node and material)
    own = own or {}
    for i, obj in enumerate(scene.objects, start=1):
        if obj.shape == "asset":
            made = _asset(d, i, obj, scene, shared, own.get(i), frames)
            if i in own and bsdfs is not None:
                bsdfs[i] = made
            continue
        shape = _shape(obj)
        shape["to_world"] = _transform(object_to_world(obj))
        if obj.shape == "chessboard":
            shape["bsdf"] = _chessboard_bsdf(obj)
        elif obj.shape in ("charuco", "circles_grid"):
            shape["bsdf"] = _printed_bsdf(obj)
        else:
            shape["bsdf"] = _bsdf(scene.material_of(obj), _object_extent(obj), obj.shape)
        if obj.emitter is not None:
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": obj.emitter.radiance}}
        d[shape_key(i)] = shape
    for i, light in enumerate(scene.lights):
        d[f"light{i}"] = _light(light)
    return d


def _asset(d: dict, instance_id: int, obj, scene, shared: dict, own: dict | None, frames: dict | None = None) -> list:
    """An asset object: its shapegroup (one per file, node and material, or its own) and instance; its BSDFs (:mod:`render.engine.asset_builder`)."""
    from ..scene.asset_nodes import object_asset
    from ..scene.description import ImageTexture
    from .asset_builder import add_asset

    material = scene.material_of(obj)
    override = _bsdf(material, (1.0, 1.0)) if obj.replaces_materials else None
    key = (str(obj.file), obj.units, obj.node, material.model_dump_json() if obj.replaces_materials else None)
    if own is not None and "base_color.file" in own:  # the image a frame swaps, loaded as a scene's image texture
        own = {**own, "base_color.file": texture_dict(ImageTexture(type="image", file=own["base_color.file"]), (1.0, 1.0))}
    return add_asset(d, instance_id, object_asset(obj.file, obj.units, obj.node), object_to_world(obj), override, shared, key, own, frames)


def spot_to_world(light) -> mi.ScalarTransform4f:
    """A spot light's frame: at ``position``, its local +z towards ``look_at``."""
    return mi.ScalarTransform4f().look_at(origin=light.position, target=light.look_at, up=_any_up(light.position, light.look_at))


def directional_to_world(light) -> mi.ScalarTransform4f:
    """A directional light's frame: its local +z along ``direction`` (the way the light travels)."""
    return mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 0.0], target=light.direction, up=_any_up([0.0, 0.0, 0.0], light.direction))


def envmap_to_world(light) -> mi.ScalarTransform4f:
    """Right-handed about world +y; Mitsuba's envmap is +y up with no transform (kept as it was)."""
    return mi.ScalarTransform4f().rotate([0.0, 1.0, 0.0], light.rotation_deg)


def envmap_dict(light) -> dict:
    """The ``envmap`` emitter of an envmap light (its image read as :func:`_exr_bitmap`, :func:`_hdr_bitmap` or by Mitsuba)."""
    env = {"type": "envmap", "scale": light.scale, "to_world": envmap_to_world(light)}
    suffix = light.file.lower().rsplit(".", 1)[-1]
    if suffix in ("exr", "hdr"):
        env["bitmap"] = _exr_bitmap(light.file) if suffix == "exr" else _hdr_bitmap(light.file)
    else:
        env["filename"] = light.file
    return env


def texture_dict(tex, extent) -> dict:
    """The Mitsuba texture of a material colour (an RGB triple, a checkerboard or an image), as a scene load makes it."""
    return _texture(tex, extent)


def _light(light):
    if light.type == "point":
        return {"type": "point", "position": light.position, "intensity": {"type": "rgb", "value": light.rgb()}}
    if light.type == "spot":
        spot = {"type": "spot", "to_world": spot_to_world(light),
                "intensity": {"type": "rgb", "value": light.rgb()}, "cutoff_angle": light.cutoff_deg}
        if light.beam_width_deg is not None:
            spot["beam_width"] = light.beam_width_deg
        return spot
    if light.type == "directional":
        return {"type": "directional", "to_world": directional_to_world(light), "irradiance": {"type": "rgb", "value": light.rgb()}}
    if light.type == "constant":
        return {"type": "constant", "radiance": {"type": "rgb", "value": light.rgb()}}
    if light.type == "sunsky":
        return _sunsky(light)
    return envmap_dict(light)


#: Mitsuba's sunsky frame to ours. Its sun_coordinates put north at local -x, east at -y and the
#: zenith at +z (a mirrored compass); ours is +y up, north -z, east +x: columns are the images of
#: local x (south -> +z), y (west -> -x) and z (up -> +y), a reflection (det -1), as it must be
_SUNSKY_TO_WORLD = [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]


def sun_direction(light) -> list[float]:
    """A sunsky's ``sun_direction``, unit length (world frame)."""
    v = np.asarray(light.sun_direction, float)
    return (v / np.linalg.norm(v)).tolist()


def _sunsky(light) -> dict:
    """Mitsuba's ``sunsky``: ``sun_direction`` is a world vector (Mitsuba takes it in world space too)."""
    d = {"type": "sunsky", "to_world": mi.ScalarTransform4f(_SUNSKY_TO_WORLD), "turbidity": light.turbidity,
         "albedo": light.albedo, "sun_scale": light.sun_scale, "sky_scale": light.sky_scale}
    if light.sun_direction is not None:
        d["sun_direction"] = sun_direction(light)
    else:
        d.update(latitude=light.latitude, longitude=light.longitude, timezone=light.timezone, year=light.year,
                 month=light.month, day=light.day, hour=light.hour, minute=light.minute)
    return d


def _hdr_bitmap(path: str) -> mi.Bitmap:
    """A Radiance RGBE file as a linear float32 RGB bitmap, read by OpenCV (BGR order), as EXR files are."""
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return mi.Bitmap(np.ascontiguousarray(bgr[:, :, ::-1], np.float32), mi.Bitmap.PixelFormat.RGB)


def _exr_bitmap(path: str) -> mi.Bitmap:
    """An EXR file as a linear float32 RGB bitmap, read by the OpenEXR package.

    Mitsuba 3.9.1's own EXR reader never returns when Dr.Jit's thread pool
    has one thread (``render.threads = 1``, or a process confined to one
    CPU): reading the pixels here and handing Mitsuba the array avoids it.
    """
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = f.channels()
        names = [c for c in ("R", "G", "B") if c in channels] or sorted(channels)[:1]
        planes = [np.asarray(channels[c].pixels, np.float32) for c in names]
    rgb = np.stack(planes * 3 if len(planes) == 1 else planes, axis=2)
    return mi.Bitmap(np.ascontiguousarray(rgb), mi.Bitmap.PixelFormat.RGB)


def _any_up(origin, target):
    d = np.asarray(target, float) - np.asarray(origin, float)
    d /= np.linalg.norm(d)
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    return up.tolist()
