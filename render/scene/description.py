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
asset         ``file`` (.glb, .gltf, .obj or .ply, relative to the scene
              file), ``units`` ("m", "cm", "mm"): an imported asset with its
              own meshes and materials, in its own frame
              (:mod:`render.scene.asset_import`); ``material``, when given,
              replaces every material of the file; ``node`` takes one mesh
              node of the file, in that node's frame; ``split = true``: one
              object per mesh node, ``<name>/<node>`` (the loader expands it,
              :mod:`render.scene.asset_nodes`)
chessboard    ``inner_corners = [cols, rows]``, ``square_m``,
              ``border_squares``: a black-and-white calibration target in
              the local xy plane, normal +z, centred at the origin
charuco       ``squares = [cols, rows]``, ``square_m``, ``marker_m``,
              ``dictionary`` (a cv2.aruco name), ``border_squares``:
              OpenCV's ChArUco board, like the chessboard
circles_grid  ``pattern = [cols, rows]``, ``spacing_m``, ``radius_m``,
              ``asymmetric``, ``margin_m``: black circles on white, as
              ``cv2.findCirclesGrid`` expects them, like the chessboard
============  ==========================================================

Boards' labelled points and board frame: :mod:`render.scene.boards`.

The transform is ``scale`` (scalar or per axis), then ``rotation_deg`` (about
x, then y, then z, fixed axes), then ``position``. Instance ids are 1..N in
object order; 0 is the background.

Motion within a frame (time ``t`` in seconds since the frame's start): an
object moves at its constant ``velocity_mps`` and spins at its constant
``angular_velocity_dps`` (world frame, about the world axis through its
``position``, the origin of its own frame), so at ``t`` its rotation is
``exp(t [w]x) R0`` and its position ``position + t v`` (:meth:`Object.to_world`).
"""

from __future__ import annotations

import calendar
import math
from typing import Annotated, Any, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..errors import KeyedError
from ..validation import FileName, NonNegFloat, PositiveFloat, Strict, Vec3, typed_union
from .boards import ARUCO_DICTIONARIES, charuco_marker_count, layout, nearest_circle_distance
from .colour_temperature import TEMPERATURE_RANGE_K, blackbody_rgb, luminance_of
from .sun import sun_vector

RGB = Annotated[list[NonNegFloat], Field(min_length=3, max_length=3)]

SHAPE_FIELDS = {
    "sphere": {"radius"},
    "box": {"size"},
    "rectangle": {"size"},
    "disk": {"radius"},
    "cylinder": {"radius", "length"},
    "mesh": {"file"},
    "asset": {"file", "units", "split", "node"},
    "chessboard": {"inner_corners", "square_m", "border_squares"},
    "charuco": {"squares", "square_m", "marker_m", "dictionary", "border_squares"},
    "circles_grid": {"pattern", "spacing_m", "radius_m", "asymmetric", "margin_m"},
}
OPTIONAL_SHAPE_FIELDS = {"border_squares", "asymmetric", "margin_m", "units", "split", "node"}
#: optional fields that are refused on a shape they do not apply to when not at their
#: default (``border_squares`` predates the rule and is still ignored elsewhere)
CHECKED_OPTIONAL_FIELDS = {"asymmetric", "margin_m", "units", "split", "node"}
#: boards printed by the renderer in black and white (a ``material`` does not apply)
PRINTED_SHAPES = {"charuco", "circles_grid"}


#: conductor names with measured optical constants in Mitsuba 3.9.1 (mitsuba/data/ior;
#: "none" is a perfect mirror): another name fails only when Mitsuba loads the scene
METALS = (
    "none", "Ag", "Al", "AlAs", "AlAs_palik", "AlSb", "AlSb_palik", "Au", "Be", "Be_palik", "Cr", "CsI",
    "CsI_palik", "Cu", "Cu2O", "Cu2O_palik", "CuO", "CuO_palik", "Cu_palik", "Hg", "HgTe", "HgTe_palik",
    "Hg_palik", "Ir", "Ir_palik", "K", "K_palik", "Li", "Li_palik", "MgO", "MgO_palik", "Mo", "Mo_palik",
    "Na_palik", "Nb", "Nb_palik", "Ni_palik", "Rh", "Rh_palik", "Se", "Se-e", "Se-e_palik", "Se_palik", "SiC",
    "SiC_palik", "SnTe", "SnTe_palik", "Ta", "Ta_palik", "Te", "Te-e", "Te-e_palik", "Te_palik", "ThF4",
    "ThF4_palik", "TiC", "TiC_palik", "TiN", "TiN_palik", "TiO2", "TiO2-e", "TiO2-e_palik", "TiO2_palik", "VC",
    "VC_palik", "VN", "VN_palik", "V_palik", "W", "a-C", "d-C", "d-C_palik",
)


class Checkerboard(Strict):
    """A two-colour checkerboard texture whose squares are ``square_m`` wide on the object."""

    type: Literal["checkerboard"]
    square_m: PositiveFloat
    color0: RGB = [0.05, 0.05, 0.05]
    color1: RGB = [0.8, 0.8, 0.8]


class ImageTexture(Strict):
    """An image file (PNG, JPEG, EXR) mapped over the shape's uv square.

    ``encoding``: "srgb" for images that store sRGB-encoded values, "linear"
    for raw values; by default sRGB for a colour, linear for a scalar
    (:mod:`render.scene.textures`). ``channel`` picks one channel of a
    colour image for a scalar parameter (it makes no sense on a colour).
    """

    type: Literal["image"]
    file: FileName
    encoding: Optional[Literal["srgb", "linear"]] = None
    channel: Optional[Literal["R", "G", "B", "A"]] = None


class NormalMap(Strict):
    """A tangent-space normal map (glTF convention), linear; ``scale`` multiplies x and y as glTF's ``normalTexture.scale``."""

    file: FileName
    scale: float = 1.0


class BumpMap(Strict):
    """A height map: the surface is displaced along its normal by ``scale`` metres per unit texel value (texels in [0, 1])."""

    file: FileName
    scale: float
    channel: Optional[Literal["R", "G", "B", "A"]] = None

    @model_validator(mode="after")
    def _nonzero(self):
        if self.scale == 0.0:
            raise KeyedError("scale", "must not be 0 (a bump map of scale 0 does nothing)")
        return self


def _texture_kind(value):
    """"array" for a constant colour, else the table's ``type``."""
    return "array" if isinstance(value, list) else value.get("type") if isinstance(value, dict) else None


Texture = typed_union({"array": RGB, "checkerboard": Checkerboard, "image": ImageTexture},
                      "[r, g, b] or a table with type = 'checkerboard' or 'image'", _texture_kind)
Fraction = Annotated[float, Field(ge=0, le=1)]
UnitRGB = Annotated[list[Fraction], Field(min_length=3, max_length=3)]
#: a principled colour: [r, g, b] in [0, 1] or an image
ColourValue = typed_union({"array": UnitRGB, "image": ImageTexture}, "[r, g, b] or a table with type = 'image'", _texture_kind)
#: a principled scalar: a number in [0, 1] or (one channel of) an image
ScalarValue = typed_union({"number": Fraction, "image": ImageTexture}, "a number in [0, 1] or a table with type = 'image'",
                          lambda v: "number" if isinstance(v, (int, float)) and not isinstance(v, bool) else _texture_kind(v))
#: the principled material's keys besides base_color (ScalarValue each); specular is a number
PRINCIPLED_SCALARS = ("roughness", "metallic", "anisotropic", "spec_trans", "clearcoat", "sheen", "opacity")


class Material(Strict):
    """A BSDF.

    ``diffuse`` (``color``), ``plastic`` (``color``, ``ior``), ``conductor`` and
    ``rough_conductor`` (``metal``: a Mitsuba conductor name such as "Au",
    "Ag", "Cu", "Al"; ``roughness``: GGX alpha, default 0.1), ``dielectric``
    (``ior``), ``principled`` (Mitsuba's principled BSDF: ``base_color``
    and the :data:`PRINCIPLED_SCALARS`, each a constant or an image;
    ``specular`` a number, or ``ior`` instead of it). Every type takes
    ``normal_map`` and ``bump_map``.
    """

    type: Literal["diffuse", "plastic", "conductor", "rough_conductor", "dielectric", "principled"] = "diffuse"
    color: Optional[Texture] = None
    ior: Annotated[float, Field(ge=1.0, le=4.0)] = 1.5
    metal: Literal[METALS] = "Al"
    #: GGX alpha of a rough_conductor (a number in (0, 1], default 0.1); a principled material's
    #: roughness (default 0.5), a number in [0, 1] or an image
    roughness: Optional[ScalarValue] = None
    two_sided: bool = False
    base_color: Optional[ColourValue] = None
    metallic: Optional[ScalarValue] = None
    specular: Optional[Fraction] = None
    anisotropic: Optional[ScalarValue] = None
    spec_trans: Optional[ScalarValue] = None
    clearcoat: Optional[ScalarValue] = None
    sheen: Optional[ScalarValue] = None
    opacity: Optional[ScalarValue] = None
    normal_map: Optional[NormalMap] = None
    bump_map: Optional[BumpMap] = None

    @model_validator(mode="after")
    def _fields(self):
        if self.color is not None and self.type not in ("diffuse", "plastic"):
            raise KeyedError("color", f"applies to diffuse and plastic materials, not {self.type}")
        if isinstance(self.color, ImageTexture) and self.color.channel is not None:
            raise KeyedError("color.channel", "a colour takes all three channels of its image")
        if self.type != "principled":
            for key in ("base_color", "specular", *PRINCIPLED_SCALARS):
                if getattr(self, key) is not None and key != "roughness":
                    raise KeyedError(key, f"applies to principled materials, not {self.type}")
            if isinstance(self.roughness, ImageTexture):
                raise KeyedError("roughness", f"an image roughness applies to principled materials, not {self.type}")
            if self.roughness is not None and self.roughness == 0.0:
                raise KeyedError("roughness", "a rough_conductor's GGX alpha must be > 0")
            return self
        if self.specular is not None and "ior" in self.model_fields_set:
            raise KeyedError("ior", "a principled material takes specular or ior, not both")
        if isinstance(self.base_color, ImageTexture) and self.base_color.channel is not None:
            raise KeyedError("base_color.channel", "a colour takes all three channels of its image")
        return self

    @property
    def ggx_alpha(self) -> float:
        """A rough_conductor's GGX alpha."""
        return 0.1 if self.roughness is None else float(self.roughness)

    def image_files(self) -> list[tuple[str, object]]:
        """``(dotted key, table)`` of every image this material reads (a table with a ``file``)."""
        items = []
        for key in ("color", "base_color", *PRINCIPLED_SCALARS):
            tex = getattr(self, key)
            if isinstance(tex, ImageTexture):
                items.append((key, tex))
        for key in ("normal_map", "bump_map"):
            if getattr(self, key) is not None:
                items.append((key, getattr(self, key)))
        return items


class AreaEmitter(Strict):
    radiance: RGB


class Object(Strict):
    name: Optional[str] = None
    shape: Literal["sphere", "box", "rectangle", "disk", "cylinder", "mesh", "asset", "chessboard", "charuco", "circles_grid"]
    radius: Optional[PositiveFloat] = None
    size: Optional[Annotated[list[PositiveFloat], Field(min_length=2, max_length=3)]] = None
    length: Optional[PositiveFloat] = None
    file: Optional[FileName] = None
    #: asset: the units of the file's coordinates (glTF is always metres)
    units: Literal["m", "cm", "mm"] = "m"
    #: asset: one object per mesh node, named ``<name>/<node>`` (the loader expands it)
    split: bool = False
    #: asset: the object is this one mesh node of the file, in the node's own frame
    node: Optional[str] = None
    inner_corners: Optional[Annotated[list[Annotated[int, Field(ge=2, le=200)]], Field(min_length=2, max_length=2)]] = None
    square_m: Optional[PositiveFloat] = None
    border_squares: Annotated[int, Field(ge=0, le=20)] = 1
    #: charuco: [cols, rows] of squares; marker side (m); a cv2.aruco predefined dictionary name
    squares: Optional[Annotated[list[Annotated[int, Field(ge=2, le=200)]], Field(min_length=2, max_length=2)]] = None
    marker_m: Optional[PositiveFloat] = None
    dictionary: Optional[str] = None
    #: circles_grid: [cols, rows] of circles, centre spacing (m), radius (m), OpenCV's asymmetric
    #: layout, white paper beyond the outermost circles (m, default spacing_m)
    pattern: Optional[Annotated[list[Annotated[int, Field(ge=2, le=200)]], Field(min_length=2, max_length=2)]] = None
    spacing_m: Optional[PositiveFloat] = None
    radius_m: Optional[PositiveFloat] = None
    asymmetric: bool = False
    margin_m: Optional[NonNegFloat] = None
    position: Vec3 = [0.0, 0.0, 0.0]
    rotation_deg: Vec3 = [0.0, 0.0, 0.0]
    scale: typed_union({"number": PositiveFloat, "array": Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]},
                       "a number > 0 or three of them [x, y, z]") = 1.0
    #: constant velocity (world frame) for rolling shutter and motion blur
    velocity_mps: Vec3 = [0.0, 0.0, 0.0]
    #: constant angular velocity (world frame, degrees per second) about the world axis through
    #: ``position`` (the object's own origin), for rolling shutter and motion blur
    angular_velocity_dps: Vec3 = [0.0, 0.0, 0.0]
    material: typed_union({"string": str, "table": Material}, "the name of a material in [materials] or a material table") = Material()
    emitter: Optional[AreaEmitter] = None

    @model_validator(mode="after")
    def _shape_fields(self):
        needed = SHAPE_FIELDS[self.shape]
        for f in sorted(needed - OPTIONAL_SHAPE_FIELDS):
            if getattr(self, f) is None:
                raise KeyedError(f, f"required for a {self.shape}")
        every = set().union(*SHAPE_FIELDS.values()) - OPTIONAL_SHAPE_FIELDS
        for f in sorted(every - needed):
            if getattr(self, f) is not None:
                raise KeyedError(f, f"does not apply to a {self.shape}")
        for f in sorted(CHECKED_OPTIONAL_FIELDS - needed):
            if getattr(self, f) != type(self).model_fields[f].default:
                raise KeyedError(f, f"does not apply to a {self.shape}")
        want = {"box": 3, "rectangle": 2}.get(self.shape)
        if want and len(self.size) != want:
            raise KeyedError("size", f"a {self.shape}'s size has {want} numbers (got {len(self.size)})")
        if self.shape == "asset" and self.emitter is not None:
            raise KeyedError("emitter", "does not apply to an asset: its emission comes from its file's materials")
        if self.split and self.node is not None:
            raise KeyedError("split", "an object is either one node of the file (node) or split into all of them, not both")
        if self.shape in PRINTED_SHAPES and self.material != Material():
            raise KeyedError("material", f"does not apply to a {self.shape}: it is printed black and white on a diffuse sheet")
        if self.shape == "charuco":
            self._check_charuco()
        if self.shape == "circles_grid":
            nearest = nearest_circle_distance(self.spacing_m, self.asymmetric)
            if not 2 * self.radius_m < nearest:
                raise KeyedError("radius_m", f"circles of radius {self.radius_m:g} m overlap: centres {nearest:g} m apart "
                                 f"({'spacing_m sqrt(2) in an asymmetric grid' if self.asymmetric else 'spacing_m'}) need radius_m < {nearest / 2:g}")
        return self

    def _check_charuco(self):
        if self.dictionary not in ARUCO_DICTIONARIES:
            raise KeyedError("dictionary", f"unknown cv2.aruco dictionary {self.dictionary!r}: one of DICT_4X4_50 ... DICT_7X7_1000 "
                             "(4X4, 5X5, 6X6, 7X7 with 50, 100, 250 or 1000 markers), DICT_ARUCO_ORIGINAL, DICT_APRILTAG_16h5, "
                             "DICT_APRILTAG_25h9, DICT_APRILTAG_36h10, DICT_APRILTAG_36h11, DICT_ARUCO_MIP_36h12")
        if not self.marker_m < self.square_m:
            raise KeyedError("marker_m", f"a marker must be smaller than its square (marker_m {self.marker_m:g} m >= square_m {self.square_m:g} m)")
        have, need = ARUCO_DICTIONARIES[self.dictionary][0], charuco_marker_count(self.squares)
        if need > have:
            cols, rows = self.squares
            raise KeyedError("dictionary", f"{self.dictionary} has {have} markers; a {cols} x {rows} ChArUco board needs {need} (one per white square)")

    @property
    def replaces_materials(self) -> bool:
        """An asset whose ``material`` is given: it replaces every material of the file."""
        return self.shape == "asset" and "material" in self.model_fields_set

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

    @property
    def moves(self) -> bool:
        """Whether the object moves within a frame (a velocity or an angular velocity)."""
        return bool(any(self.velocity_mps) or any(self.angular_velocity_dps))

    def spin(self, time_s: float) -> np.ndarray:
        """``exp(t [w]x)``: the world-frame rotation (3, 3) the angular velocity turns the object by in ``time_s`` seconds.

        Rodrigues' formula of the rotation vector ``w t`` (``w`` in rad/s);
        exactly the identity without an angular velocity.
        """
        rotvec = np.radians(np.asarray(self.angular_velocity_dps, float)) * time_s
        angle = float(np.linalg.norm(rotvec))
        if angle == 0.0:
            return np.eye(3)
        kx, ky, kz = rotvec / angle
        k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
        return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)

    def rotation_at(self, time_s: float = 0.0) -> np.ndarray:
        """Rotation (3, 3, local -> world) at ``time_s`` seconds: ``spin(t) @ rotation_matrix()``."""
        if not any(self.angular_velocity_dps):  # the very matrix of rotation_deg
            return self.rotation_matrix()
        return self.spin(time_s) @ self.rotation_matrix()

    def to_world(self, time_s: float = 0.0) -> np.ndarray:
        """4x4 local-to-world matrix at ``time_s`` seconds (constant velocity and angular velocity)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation_at(time_s) * self.scale_vector()[None, :]
        m[:3, 3] = np.asarray(self.position, float) + time_s * np.asarray(self.velocity_mps, float)
        return m

    def motion(self, time_s: float) -> np.ndarray:
        """4x4 rigid map from the object's pose at time 0 to its pose at ``time_s``: ``to_world(t) to_world(0)^-1``.

        ``[S | p0 + v t - S p0]`` with ``S = spin(t)``: a turn about the axis through
        ``position`` and the shift by the velocity.
        """
        spin, p0 = self.spin(time_s), np.asarray(self.position, float)
        m = np.eye(4)
        m[:3, :3] = spin
        m[:3, 3] = p0 + time_s * np.asarray(self.velocity_mps, float) - spin @ p0
        return m

    def rectangle_size_m(self) -> tuple[float, float]:
        """A rectangle's (width, height) along its local x and y, metres, ``scale`` applied."""
        s = self.scale_vector()
        return float(self.size[0] * s[0]), float(self.size[1] * s[1])

    def board_size_m(self) -> tuple[float, float]:
        """A board (chessboard, charuco, circles_grid): (width, height) of the whole print including the margin, before ``scale``."""
        if self.shape != "chessboard":
            lay = layout(self)
            return lay.width_m, lay.height_m
        cols, rows = self.inner_corners
        b = 2 * self.border_squares
        return (cols + 1 + b) * self.square_m, (rows + 1 + b) * self.square_m

    def chessboard_corners(self) -> np.ndarray:
        """Chessboard: inner corners in world coordinates, shape (rows*cols, 3).

        Row-major in the order ``cv2.findChessboardCorners`` reports them for
        an upright view of the board (local +y up in the image): rows from
        local +y down to -y, columns from local -x to +x, i.e. corner
        ``(i, j)`` at ``((i - (cols-1)/2) sq, ((rows-1)/2 - j) sq, 0)``, then
        transformed to the world.
        """
        cols, rows = self.inner_corners
        sq = self.square_m
        i, j = np.meshgrid(np.arange(cols), np.arange(rows))
        local = np.stack([(i.ravel() - (cols - 1) / 2) * sq, ((rows - 1) / 2 - j.ravel()) * sq, np.zeros(i.size), np.ones(i.size)])
        return (self.to_world() @ local)[:3].T


#: the keys that place the sun by date, time and place (``sunsky`` without ``sun_direction``)
SUN_CLOCK_KEYS = ("latitude", "longitude", "timezone", "year", "month", "day", "hour", "minute")
#: the keys only a ``sunsky`` light takes
SUNSKY_KEYS = ("sun_direction", *SUN_CLOCK_KEYS, "turbidity", "albedo", "sun_scale", "sky_scale")

#: the field holding each coloured light's RGB (what ``temperature_k`` recolours)
LIGHT_COLOUR_FIELDS = {"point": "intensity", "spot": "intensity", "directional": "irradiance", "constant": "radiance"}


class Light(Strict):
    """A light that is not an object: point, spot, directional, constant, envmap or sunsky.

    ``intensity`` (W/sr, point and spot), ``irradiance`` (W/m^2, directional),
    ``radiance`` (W/m^2/sr, constant), ``file`` + ``scale`` + ``rotation_deg``
    (envmap, an equirectangular ``.exr`` or ``.hdr`` image, turned by
    ``rotation_deg`` about world +y, right-handed: counter-clockwise seen
    from above).

    ``name`` (default ``light_<k>``, k = 1, 2, ... in file order) lets a
    config change the light (``[scene.lights.<name>]``). ``temperature_k``
    (point, spot, directional, constant) colours the light as a blackbody of
    that temperature: its RGB becomes the blackbody's linear sRGB with the
    luminance of the RGB given (:func:`render.scene.colour_temperature.blackbody_rgb`).
    ``on = false`` (the same types) switches the light off: it emits nothing.

    ``sunsky`` is Mitsuba's Hosek-Wilkie sun and sky, world +y up, north
    -z, east +x: the sun at ``sun_direction`` (the world direction towards
    the sun), or where it stands at ``latitude`` (deg, north positive),
    ``longitude`` (deg, east positive), local standard time ``year``,
    ``month``, ``day``, ``hour``, ``minute`` in ``timezone`` (hours east of
    UTC); ``turbidity`` (1-10), ground ``albedo`` (0-1), and ``sun_scale``,
    ``sky_scale`` multiplying the model's radiance.
    """

    type: Literal["point", "spot", "directional", "constant", "envmap", "sunsky"]
    name: Optional[str] = None
    position: Optional[Vec3] = None
    look_at: Optional[Vec3] = None
    direction: Optional[Vec3] = None
    intensity: Optional[RGB] = None
    irradiance: Optional[RGB] = None
    radiance: Optional[RGB] = None
    cutoff_deg: Annotated[float, Field(gt=0, le=90)] = 20.0
    beam_width_deg: Optional[Annotated[float, Field(gt=0, le=90)]] = None
    file: Optional[FileName] = None
    scale: PositiveFloat = 1.0
    rotation_deg: float = 0.0
    sun_direction: Optional[Vec3] = None
    latitude: Optional[Annotated[float, Field(ge=-90, le=90)]] = None
    longitude: Optional[Annotated[float, Field(ge=-180, le=180)]] = None
    timezone: Optional[Annotated[float, Field(ge=-12, le=14)]] = None
    year: Optional[Annotated[int, Field(ge=1, le=9999)]] = None
    month: Optional[Annotated[int, Field(ge=1, le=12)]] = None
    day: Optional[Annotated[int, Field(ge=1, le=31)]] = None
    hour: Optional[Annotated[float, Field(ge=0, lt=24)]] = None
    minute: Annotated[float, Field(ge=0, lt=60)] = 0.0
    turbidity: Annotated[float, Field(ge=1, le=10)] = 3.0
    albedo: Annotated[float, Field(ge=0, le=1)] = 0.3
    sun_scale: NonNegFloat = 1.0
    sky_scale: NonNegFloat = 1.0
    temperature_k: Optional[Annotated[float, Field(ge=TEMPERATURE_RANGE_K[0], le=TEMPERATURE_RANGE_K[1])]] = None
    on: bool = True

    def rgb(self) -> list[float]:
        """The RGB the renderer gets: ``intensity``, ``irradiance`` or ``radiance``, coloured by ``temperature_k`` if set, 0 when off."""
        rgb = getattr(self, LIGHT_COLOUR_FIELDS[self.type])
        if not self.on:
            return [0.0, 0.0, 0.0]
        return rgb if self.temperature_k is None else blackbody_rgb(self.temperature_k, luminance_of(rgb))

    @model_validator(mode="after")
    def _fields(self):
        need = {
            "point": ["position", "intensity"],
            "spot": ["position", "look_at", "intensity"],
            "directional": ["direction", "irradiance"],
            "constant": ["radiance"],
            "envmap": ["file"],
            "sunsky": [],
        }[self.type]
        for f in need:
            if getattr(self, f) is None:
                raise KeyedError(f, f"required for a {self.type} light")
        if self.type != "sunsky":
            for f in SUNSKY_KEYS:
                if f in self.model_fields_set:
                    raise KeyedError(f, f"only a sunsky light takes it, not a {self.type} light")
        if self.temperature_k is not None and self.type not in LIGHT_COLOUR_FIELDS:
            raise KeyedError("temperature_k", f"colours a point, spot, directional or constant light, not a {self.type} light")
        if not self.on and self.type not in LIGHT_COLOUR_FIELDS:
            raise KeyedError("on", f"switches a point, spot, directional or constant light off, not a {self.type} light")
        if self.type != "envmap" and "rotation_deg" in self.model_fields_set:
            raise KeyedError("rotation_deg", f"only an envmap light takes it, not a {self.type} light")
        if self.type == "sunsky":
            self._sun()
        if self.type == "spot" and np.allclose(self.position, self.look_at):
            raise KeyedError("look_at", "a spot light's look_at must differ from its position")
        if self.type == "directional" and not np.any(self.direction):
            raise KeyedError("direction", "must not be zero")
        if self.beam_width_deg is not None and self.beam_width_deg > self.cutoff_deg:
            raise KeyedError("beam_width_deg", f"must not exceed cutoff_deg ({self.beam_width_deg} > {self.cutoff_deg})")
        return self

    def _sun(self):
        """A sunsky's sun: ``sun_direction`` or the whole date, time and place, not both."""
        if self.sun_scale == 0 and self.sky_scale == 0:
            raise KeyedError("sky_scale", "sun_scale and sky_scale are both 0: the light gives nothing")
        clock = [f for f in SUN_CLOCK_KEYS if f in self.model_fields_set]
        if self.sun_direction is not None:
            if clock:
                raise KeyedError(clock[0], "a sunsky light takes sun_direction or the date, time and place, not both")
            if not np.any(self.sun_direction):
                raise KeyedError("sun_direction", "must not be zero")
            if self.sun_direction[1] < 0:
                # Mitsuba's sky is black with the sun below the horizon (its model covers elevations 0-90 deg)
                raise KeyedError("sun_direction", "the sun is below the horizon (y < 0; world +y is up)")
            return
        for f in SUN_CLOCK_KEYS[:-1]:  # minute defaults to 0
            if getattr(self, f) is None:
                raise KeyedError(f, "required for a sunsky light without sun_direction (or give sun_direction)")
        days = calendar.monthrange(self.year, self.month)[1]
        if self.day > days:
            raise KeyedError("day", f"{self.year}-{self.month:02d} has {days} days, not {self.day}")
        sun = sun_vector(self.latitude, self.longitude, self.timezone, self.year, self.month, self.day, self.hour, self.minute)
        if sun[1] < 0:  # Mitsuba would render a black sky, with a warning in its log
            elevation = math.degrees(math.asin(sun[1]))
            raise KeyedError("hour", f"the sun is below the horizon then (elevation {elevation:.1f} deg): a black sky")


class Scene(Strict):
    """A whole scene file. ``path`` is filled by the loader (for relative files).

    ``placement`` is the file's ``[placement]`` table as written: plain
    data, checked against the scene (its ``support`` names one of the
    objects) by the command that places it (:mod:`render.dataset.placed`),
    its relative ``assets`` relative to the scene file's folder.
    """

    materials: dict[str, Material] = {}
    objects: list[Object] = []
    lights: list[Light] = []
    placement: Optional[dict[str, Any]] = None
    path: Optional[str] = None

    @model_validator(mode="before")
    @classmethod
    def _no_path(cls, data):
        if isinstance(data, dict) and "path" in data:  # filled by the loader, not a key of the file
            raise KeyedError("path", "unknown key")
        return data

    @model_validator(mode="after")
    def _names(self):
        seen = set()
        for i, obj in enumerate(self.objects):
            if obj.name is None:
                obj.name = f"object_{i + 1}"
            if obj.name in seen:
                raise KeyedError(f"objects[{i}].name", f"{obj.name!r} is used by an earlier object too")
            seen.add(obj.name)
            if isinstance(obj.material, str) and obj.material not in self.materials:
                raise KeyedError(f"objects[{i}].material", f"no material named {obj.material!r} in [materials]")
        lights = set()
        for i, light in enumerate(self.lights):
            if light.name is None:
                light.name = f"light_{i + 1}"
            if light.name in lights:
                raise KeyedError(f"lights[{i}].name", f"{light.name!r} is used by an earlier light too")
            lights.add(light.name)
        if not self.objects and not self.lights:
            raise KeyedError("objects", "the scene has no objects and no lights")
        return self

    def material_of(self, obj: Object) -> Material:
        return self.materials[obj.material] if isinstance(obj.material, str) else obj.material

    def object(self, name: str) -> Object:
        """The object called ``name`` (``KeyError`` when there is none)."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(name)

    def instance_id(self, name: str) -> int:
        """1-based id of the named object (0 is the background)."""
        return [o.name for o in self.objects].index(name) + 1
