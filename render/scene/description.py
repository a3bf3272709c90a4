"""The scene format: objects (shape + transform + material [+ area emitter]) and lights.

Units: metres, radiance in W m^-2 sr^-1 per channel, intensity in W sr^-1,
irradiance in W m^-2. Shapes in their local frame before the transform:

============  ==========================================================
shape         geometry (local frame)
============  ==========================================================
sphere        ``radius``, centred at the origin
box           ``size = [x, y, z]``, centred at the origin
rectangle     ``size = [x, y]`` in the local xy plane, normal +z
disk          ``radius`` in the local xy plane, normal +z
cylinder      ``radius``, ``length`` along local +z from z = 0
mesh          ``file`` (.obj or .ply, relative to the scene file)
chessboard    ``inner_corners = [cols, rows]``, ``square_m``,
              ``border_squares``: a black-and-white calibration target in
              the local xy plane, normal +z, centred at the origin
============  ==========================================================

The transform is ``scale`` (scalar or per axis), then ``rotation_deg`` (about
x, then y, then z, fixed axes), then ``position``. Instance ids are 1..N in
object order; 0 is the background.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
RGB = Annotated[list[NonNegFloat], Field(min_length=3, max_length=3)]

SHAPE_FIELDS = {
    "sphere": {"radius"},
    "box": {"size"},
    "rectangle": {"size"},
    "disk": {"radius"},
    "cylinder": {"radius", "length"},
    "mesh": {"file"},
    "chessboard": {"inner_corners", "square_m", "border_squares"},
}
OPTIONAL_SHAPE_FIELDS = {"border_squares"}


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class Checkerboard(Strict):
    """A two-colour checkerboard texture whose squares are ``square_m`` wide on the object."""

    type: Literal["checkerboard"]
    square_m: PositiveFloat
    color0: RGB = [0.05, 0.05, 0.05]
    color1: RGB = [0.8, 0.8, 0.8]


class ImageTexture(Strict):
    """An image file (PNG, JPEG, EXR) mapped over the shape's uv square."""

    type: Literal["image"]
    file: str
    #: "srgb" for 8-bit images that store sRGB-encoded colour, "linear" for raw values
    encoding: Literal["srgb", "linear"] = "srgb"


Texture = Union[RGB, Checkerboard, ImageTexture]


class Material(Strict):
    """A BSDF.

    ``diffuse`` (``color``), ``plastic`` (``color``, ``ior``), ``conductor`` and
    ``rough_conductor`` (``metal``: a Mitsuba conductor name such as "Au",
    "Ag", "Cu", "Al"; ``roughness``: GGX alpha), ``dielectric`` (``ior``).
    """

    type: Literal["diffuse", "plastic", "conductor", "rough_conductor", "dielectric"] = "diffuse"
    color: Optional[Texture] = None
    ior: Annotated[float, Field(ge=1.0, le=4.0)] = 1.5
    metal: str = "Al"
    roughness: Annotated[float, Field(gt=0, le=1)] = 0.1
    two_sided: bool = False

    @model_validator(mode="after")
    def _fields(self):
        if self.color is not None and self.type not in ("diffuse", "plastic"):
            raise ValueError(f"color applies to diffuse and plastic materials, not {self.type}")
        return self


class AreaEmitter(Strict):
    radiance: RGB


class Object(Strict):
    name: Optional[str] = None
    shape: Literal["sphere", "box", "rectangle", "disk", "cylinder", "mesh", "chessboard"]
    radius: Optional[PositiveFloat] = None
    size: Optional[Annotated[list[PositiveFloat], Field(min_length=2, max_length=3)]] = None
    length: Optional[PositiveFloat] = None
    file: Optional[str] = None
    inner_corners: Optional[Annotated[list[Annotated[int, Field(ge=2, le=200)]], Field(min_length=2, max_length=2)]] = None
    square_m: Optional[PositiveFloat] = None
    border_squares: Annotated[int, Field(ge=0, le=20)] = 1
    position: Vec3 = [0.0, 0.0, 0.0]
    rotation_deg: Vec3 = [0.0, 0.0, 0.0]
    scale: Union[PositiveFloat, Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]] = 1.0
    #: constant velocity (world frame) for rolling shutter and motion blur
    velocity_mps: Vec3 = [0.0, 0.0, 0.0]
    material: Union[str, Material] = Material()
    emitter: Optional[AreaEmitter] = None

    @model_validator(mode="after")
    def _shape_fields(self):
        needed = SHAPE_FIELDS[self.shape]
        for f in sorted(needed - OPTIONAL_SHAPE_FIELDS):
            if getattr(self, f) is None:
                raise ValueError(f"a {self.shape} needs '{f}'")
        every = set().union(*SHAPE_FIELDS.values()) - OPTIONAL_SHAPE_FIELDS
        for f in sorted(every - needed):
            if getattr(self, f) is not None:
                raise ValueError(f"'{f}' does not apply to a {self.shape}")
        want = {"box": 3, "rectangle": 2}.get(self.shape)
        if want and len(self.size) != want:
            raise ValueError(f"a {self.shape}'s size has {want} numbers (got {len(self.size)})")
        return self

    def scale_vector(self) -> np.ndarray:
        s = self.scale
        return np.full(3, float(s)) if isinstance(s, float) else np.asarray(s, float)

    def rotation_matrix(self) -> np.ndarray:
        """``Rz @ Ry @ Rx`` of ``rotation_deg``."""
        ax, ay, az = (math.radians(a) for a in self.rotation_deg)
        cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
        rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        return rz @ ry @ rx

    def to_world(self, time_s: float = 0.0) -> np.ndarray:
        """4x4 local-to-world matrix at ``time_s`` seconds (constant velocity)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation_matrix() * self.scale_vector()[None, :]
        m[:3, 3] = np.asarray(self.position, float) + time_s * np.asarray(self.velocity_mps, float)
        return m

    def board_size_m(self) -> tuple[float, float]:
        """Chessboard: (width, height) of the whole board including the border."""
        cols, rows = self.inner_corners
        b = 2 * self.border_squares
        return (cols + 1 + b) * self.square_m, (rows + 1 + b) * self.square_m

    def chessboard_corners(self) -> np.ndarray:
        """Chessboard: inner corners in world coordinates, shape (rows*cols, 3).

        Row-major from the local (-x, -y) corner: ``(i - (cols-1)/2) sq,
        (j - (rows-1)/2) sq, 0`` for row j, column i (local frame), then
        transformed. The grid is symmetric, so OpenCV's detection order
        matches it up to a 180-degree turn of the board.
        """
        cols, rows = self.inner_corners
        sq = self.square_m
        i, j = np.meshgrid(np.arange(cols), np.arange(rows))
        local = np.stack([(i.ravel() - (cols - 1) / 2) * sq, (j.ravel() - (rows - 1) / 2) * sq, np.zeros(i.size), np.ones(i.size)])
        return (self.to_world() @ local)[:3].T


class Light(Strict):
    """A light that is not an object: point, spot, directional, constant or envmap.

    ``intensity`` (W/sr, point and spot), ``irradiance`` (W/m^2, directional),
    ``radiance`` (W/m^2/sr, constant), ``file`` + ``scale`` (envmap, an
    equirectangular image).
    """

    type: Literal["point", "spot", "directional", "constant", "envmap"]
    position: Optional[Vec3] = None
    look_at: Optional[Vec3] = None
    direction: Optional[Vec3] = None
    intensity: Optional[RGB] = None
    irradiance: Optional[RGB] = None
    radiance: Optional[RGB] = None
    cutoff_deg: Annotated[float, Field(gt=0, le=90)] = 20.0
    beam_width_deg: Optional[Annotated[float, Field(gt=0, le=90)]] = None
    file: Optional[str] = None
    scale: PositiveFloat = 1.0

    @model_validator(mode="after")
    def _fields(self):
        need = {
            "point": ["position", "intensity"],
            "spot": ["position", "look_at", "intensity"],
            "directional": ["direction", "irradiance"],
            "constant": ["radiance"],
            "envmap": ["file"],
        }[self.type]
        for f in need:
            if getattr(self, f) is None:
                raise ValueError(f"a {self.type} light needs '{f}'")
        if self.type == "spot" and np.allclose(self.position, self.look_at):
            raise ValueError("a spot light's look_at must differ from its position")
        if self.type == "directional" and not np.any(self.direction):
            raise ValueError("a directional light's direction must not be zero")
        if self.beam_width_deg is not None and self.beam_width_deg > self.cutoff_deg:
            raise ValueError("beam_width_deg must not exceed cutoff_deg")
        return self


class Scene(Strict):
    """A whole scene file. ``path`` is filled by the loader (for relative files)."""

    materials: dict[str, Material] = {}
    objects: list[Object] = []
    lights: list[Light] = []
    path: Optional[str] = None

    @model_validator(mode="after")
    def _names(self):
        seen = set()
        for i, obj in enumerate(self.objects):
            if obj.name is None:
                obj.name = f"object_{i + 1}"
            if obj.name in seen:
                raise ValueError(f"object name {obj.name!r} is used twice")
            seen.add(obj.name)
            if isinstance(obj.material, str) and obj.material not in self.materials:
                raise ValueError(f"objects[{i}].material: no material named {obj.material!r} in [materials]")
        if not self.objects and not self.lights:
            raise ValueError("the scene has no objects and no lights")
        return self

    def material_of(self, obj: Object) -> Material:
        return self.materials[obj.material] if isinstance(obj.material, str) else obj.material

    def object(self, name: str) -> Object:
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(name)

    def instance_id(self, name: str) -> int:
        """1-based id of the named object (0 is the background)."""
        return [o.name for o in self.objects].index(name) + 1
