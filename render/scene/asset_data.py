"""An imported asset as plain data: meshes, principled materials and textures, ready for the engine.

Every asset reader (glTF, OBJ + MTL, PLY and BOP models) returns an
:class:`Asset`; the scene description only names the file, and the engine
turns an :class:`Asset` into one Mitsuba ``shapegroup`` placed by an
``instance``. Nothing here imports Mitsuba.

Conventions
-----------
* Positions and normals are in the asset's own frame, in metres (the file's
  units already applied; the glTF node tree already composed), right-handed,
  glTF's +y up; no axis swap.
* Texture coordinates follow glTF: ``(0, 0)`` is the top-left corner of the
  image, ``v`` grows downwards. The engine converts to Mitsuba's convention.
* Triangles are counter-clockwise seen from the front (a node with a
  negative determinant has had its winding flipped by the reader).
* Texture pixels are stored as the image stores them: row 0 is the top row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Optional, Union

import numpy as np

RGB = tuple[float, float, float]


class AssetError(ValueError):
    """An asset file that cannot be read: one line saying what is wrong and where in the file (not naming the file)."""


@dataclass(frozen=True, eq=False)
class Texture:
    """An image texture in memory, decoded once.

    Attributes
    ----------
    data : ndarray, shape (H, W, C)
        ``uint8`` (with ``encoding`` "srgb" or "linear") or ``float32``
        (always linear). C is 1 (a scalar parameter, a mask) or 3 (a colour,
        a tangent-space normal). Row 0 is the top of the image.
    encoding : {"srgb", "linear"}
        The transfer function of ``uint8`` data; "srgb" is decoded by the
        renderer, so the texels are never converted twice.
    wrap_u, wrap_v : {"repeat", "mirror", "clamp"}
    filter : {"bilinear", "nearest"}
    uv_transform : ndarray, shape (3, 3)
        Homogeneous 2D transform from the mesh's texture coordinates (glTF
        convention) to this texture's (KHR_texture_transform: T * R * S).
    texcoord : int
        Which coordinate set (0 or 1) the texture reads.
    source : str
        Where the texels came from, for messages and caches
        (``"mug.glb#images[2]"``, a file name).
    """

    data: np.ndarray
    encoding: Literal["srgb", "linear"] = "linear"
    wrap_u: Literal["repeat", "mirror", "clamp"] = "repeat"
    wrap_v: Literal["repeat", "mirror", "clamp"] = "repeat"
    filter: Literal["bilinear", "nearest"] = "bilinear"
    uv_transform: np.ndarray = field(default_factory=lambda: np.eye(3))
    texcoord: int = 0
    source: str = ""

    @property
    def channels(self) -> int:
        """Number of channels C."""
        return int(self.data.shape[2])


#: a material parameter: a constant (number or linear RGB) or a texture
Value = Union[float, RGB, Texture]


@dataclass(eq=False)
class PrincipledMaterial:
    """Mitsuba's ``principled`` BSDF with its textures, plus opacity, normal/bump maps and emission.

    Factors are already multiplied into textures (Mitsuba has no texture x
    factor node), so every parameter is exactly one constant or one texture.
    Colours are linear RGB in [0, 1]; scalars are in [0, 1] unless stated.

    Attributes
    ----------
    name : str
    base_color : float, RGB or Texture (3 channels)
    roughness, metallic, specular, spec_tint, anisotropic, sheen, sheen_tint,
    clearcoat, clearcoat_gloss, spec_trans : float or Texture (1 channel)
        Mitsuba's ``principled`` parameters of the same names.
    eta : float or None
        Interior index of refraction; when set it replaces ``specular``
        (Mitsuba takes one or the other).
    opacity : float or Texture (1 channel)
        1 opaque; otherwise the BSDF is wrapped in a ``mask``.
        glTF MASK mode arrives here already thresholded to 0 or 1.
    normal_map : Texture (3 channels, linear) or None
        Tangent space, glTF convention: red +x along +u, green +y towards
        the top of the image, blue out of the surface; texel values in
        [0, 1] encode components in [-1, 1].
    normal_scale : float
        glTF's ``normalTexture.scale`` (x and y of the decoded normal).
    bump_map : Texture (1 channel) or None
    bump_scale : float
        Height in metres per unit texel value.
    emission : RGB, Texture (3 channels) or None
        Emitted radiance, W m^-2 sr^-1 per channel (an area emitter).
    double_sided : bool
    """

    name: str = ""
    base_color: Value = (0.8, 0.8, 0.8)
    roughness: Value = 0.5
    metallic: Value = 0.0
    specular: Value = 0.5
    spec_tint: Value = 0.0
    anisotropic: Value = 0.0
    sheen: Value = 0.0
    sheen_tint: Value = 0.0
    clearcoat: Value = 0.0
    clearcoat_gloss: Value = 0.0
    spec_trans: Value = 0.0
    eta: Optional[float] = None
    opacity: Value = 1.0
    normal_map: Optional[Texture] = None
    normal_scale: float = 1.0
    bump_map: Optional[Texture] = None
    bump_scale: float = 1.0
    emission: Optional[Value] = None
    double_sided: bool = False


class _OnFirstRead:
    """A dataclass field that may be given a function of no arguments in place of its value: called when the field is first read.

    For data that a reader offers but no renderer reads (generated
    tangents): made only when something reads it, then kept. Two threads
    reading it at once may both make it (the same array).
    """

    def __set_name__(self, owner, name: str):
        self._slot = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return None  # the field's default
        value = obj.__dict__[self._slot]
        if callable(value):
            value = obj.__dict__[self._slot] = value()
        return value

    def __set__(self, obj, value) -> None:
        obj.__dict__[self._slot] = value


@dataclass(eq=False)
class MeshPart:
    """One triangle mesh of an asset (a glTF primitive, an OBJ material group, a PLY file).

    Attributes
    ----------
    name : str
        The node's name (unique within the asset: ``"<node>"`` or
        ``"<node>.<k>"`` for a node's k-th primitive); ``split = true``
        names the object ``<asset>/<node>``.
    node : str
        The node the part belongs to (parts of one node form one object
        when split).
    node_to_asset : ndarray, shape (4, 4)
        The node's frame in the asset frame (metres): its model frame
        when the asset is split.
    positions : ndarray, shape (N, 3), float64
        Asset frame, metres.
    faces : ndarray, shape (M, 3), int64
        Vertex indices, counter-clockwise from the front.
    normals : ndarray, shape (N, 3) or None
        Unit per-vertex normals, asset frame.
    uv0, uv1 : ndarray, shape (N, 2) or None
        Texture coordinates, glTF convention.
    tangents : ndarray, shape (N, 4) or None
        Unit tangent (asset frame) and handedness w = +-1 (glTF; MikkTSpace
        when the file had none and a normal map needs them). A reader may
        pass a function of no arguments that makes them: it is called when
        the attribute is first read (the renderer reads none: Mitsuba's
        ``normalmap`` builds its frame from the texture coordinates).
    colors : ndarray, shape (N, 3) or None
        Linear vertex colours (glTF COLOR_0, PLY), multiplying the base colour.
    material : int or None
        Index into :attr:`Asset.materials` (None: the default material).
    """

    name: str
    node: str
    node_to_asset: np.ndarray
    positions: np.ndarray
    faces: np.ndarray
    normals: Optional[np.ndarray] = None
    uv0: Optional[np.ndarray] = None
    uv1: Optional[np.ndarray] = None
    tangents: Optional[np.ndarray] = _OnFirstRead()
    colors: Optional[np.ndarray] = None
    material: Optional[int] = None


@dataclass(eq=False)
class Asset:
    """A whole asset file, read and checked.

    Attributes
    ----------
    file : Path
    sha256 : str
        Of the file's bytes (the JSON's ``objects.<name>.asset.sha256``);
        filled by :func:`render.scene.asset_import.read_asset`, empty from a
        reader called directly.
    units : {"m", "cm", "mm"}
        The units the file was read in (already applied to the positions).
    parts : list of MeshPart
    materials : list of PrincipledMaterial
    lights : list of dict
        KHR_lights_punctual lights when the asset is a whole scene (plain
        scene-format light tables, asset frame), else empty.
    bop_obj_id : int or None
        The BOP id of a BOP model (``obj_000005.ply`` -> 5).
    """

    file: Path
    sha256: str
    units: Literal["m", "cm", "mm"]
    parts: list[MeshPart]
    materials: list[PrincipledMaterial] = field(default_factory=list)
    lights: list[dict] = field(default_factory=list)
    bop_obj_id: Optional[int] = None

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds of every part, shape (2, 3): min and max corner, metres."""
        pts = np.concatenate([p.positions for p in self.parts])
        return np.stack([pts.min(axis=0), pts.max(axis=0)])
