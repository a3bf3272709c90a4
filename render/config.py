"""Config files: TOML, validated with pydantic, unknown keys rejected.

The keys are the contract of ``DESIGN.md``; this module adds a few that the
design leaves open (documented in the README). :func:`load_config` reads a
file, validates every key, resolves relative paths against the config file's
folder, derives the camera (so that physically impossible optics are refused
here, not in the renderer) and loads the scene description. Every problem is
reported as one line ``file: dotted.key: message`` in a
:class:`~render.errors.ConfigError`.
"""

from __future__ import annotations

import copy
import json
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator

from .errors import ConfigError, InputError, KeyedError

MAX_SIDE_PX = 16384
MAX_PIXELS = 64_000_000

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Mat3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]


def _file_name(v: str) -> str:
    if not v:
        raise ValueError("must not be empty")
    if "\x00" in v:
        raise ValueError("must not contain a NUL character")
    return v


#: a file name from a config or scene file (resolved against that file's folder)
FileName = Annotated[str, AfterValidator(_file_name)]


def toml_type(value) -> Optional[str]:
    """The TOML type of a parsed value: "boolean", "number", "string", "array", "table"."""
    for types, name in ((bool, "boolean"), ((int, float), "number"), (str, "string"), (list, "array"), (dict, "table")):
        if isinstance(value, types):
            return name
    return None


def typed_union(members: dict, expected: str, pick=toml_type):
    """A union whose branch is chosen from the value before validating it.

    Pydantic reports an error from every branch of a plain union; choosing
    the branch first (by default by the value's TOML type) leaves only the
    errors of the branch the user meant. The branch tags appear in error
    locations as ``<tag>`` and :func:`_dotted` drops them.

    Parameters
    ----------
    members : dict
        ``{tag: type}``, e.g. ``{"number": PositiveFloat, "string": Literal["auto"]}``.
    expected : str
        What the value must be, for a value no branch takes ("a number > 0 or 'auto'").
    pick : callable, optional
        ``value -> tag`` (or ``None``); the TOML type by default.
    """

    def choose(value):
        for tag, tp in members.items():  # model instances (defaults, serialisation)
            if isinstance(tp, type) and issubclass(tp, BaseModel) and isinstance(value, tp):
                return f"<{tag}>"
        tag = pick(value)
        return f"<{tag}>" if tag in members else None

    branches = tuple(Annotated[tp, Tag(f"<{tag}>")] for tag, tp in members.items())
    return Annotated[Union[branches], Discriminator(choose, custom_error_type="wrong_type", custom_error_message=f"must be {expected}")]


class Strict(BaseModel):
    """Base: unknown keys are errors, no type coercion, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


# --------------------------------------------------------------------- scene
class SceneCfg(Strict):
    file: FileName
    #: per-object overrides, ``[scene.objects.<name>]``: any field of the named
    #: object in the scene file (position, rotation_deg, scale, material, ...).
    objects: dict[str, dict[str, Any]] = {}


# -------------------------------------------------------------------- camera
class LensCfg(Strict):
    f_number: PositiveFloat
    focus_distance_m: PositiveFloat
    focal_length_mm: Optional[PositiveFloat] = None


class DistortionCfg(Strict):
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    k5: float = 0.0
    k6: float = 0.0


class MotionCfg(Strict):
    linear_velocity_mps: Vec3 = [0.0, 0.0, 0.0]
    angular_velocity_dps: Vec3 = [0.0, 0.0, 0.0]


class CameraCfg(Strict):
    model: Literal["pinhole", "thin_lens", "orthographic"] = "pinhole"
    width: Annotated[int, Field(ge=1, le=MAX_SIDE_PX)] = 640
    height: Annotated[int, Field(ge=1, le=MAX_SIDE_PX)] = 480
    # intrinsics, one of three groups (see render.camera.intrinsics)
    fx: Optional[PositiveFloat] = None
    fy: Optional[PositiveFloat] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    skew: float = 0.0
    focal_length_mm: Optional[PositiveFloat] = None
    sensor_width_mm: Optional[PositiveFloat] = None
    fov_deg: Optional[Annotated[float, Field(gt=0, lt=180)]] = None
    #: orthographic only: metres on the object per pixel (square pixels)
    metres_per_pixel: Optional[PositiveFloat] = None
    # extrinsics: position + look_at [+ up]  or  R + t (world -> camera, OpenCV)
    position: Optional[Vec3] = None
    look_at: Optional[Vec3] = None
    up: Optional[Vec3] = None
    R: Optional[Mat3] = None
    t: Optional[Vec3] = None
    lens: Optional[LensCfg] = None
    distortion: DistortionCfg = DistortionCfg()
    motion: Optional[MotionCfg] = None


# -------------------------------------------------------------------- render
class RenderCfg(Strict):
    spp: Annotated[int, Field(ge=1, le=1 << 20)] = 64
    #: Mitsuba's max_depth is a 32-bit int (-1 = unbounded)
    max_depth: Annotated[int, Field(ge=-1, le=(1 << 31) - 1)] = 8
    variant: Literal["llvm_ad_rgb", "llvm_ad_spectral"] = "llvm_ad_rgb"
    threads: Annotated[int, Field(ge=0, le=1024)] = 0
    #: Mitsuba sampler; stratified ones converge as spp^-0.67 (DESIGN.md)
    sampler: Literal["multijitter", "stratified", "orthogonal", "independent"] = "multijitter"
    #: moving objects: renders per frame, each with the objects frozen at one
    #: pose ("auto": so that they move <= 0.25 px per slice, see render.sensor.rolling_shutter)
    time_slices: typed_union({"string": Literal["auto"], "number": Annotated[int, Field(ge=1, le=4096)]}, "'auto' or a whole number 1..4096") = "auto"
    #: upper bound of the "auto" slice count
    max_time_slices: Annotated[int, Field(ge=1, le=4096)] = 64

    @field_validator("max_depth")
    @classmethod
    def _depth(cls, v):
        if v == 0:
            raise ValueError("must be -1 (unbounded) or >= 1 (got 0)")
        return v


# -------------------------------------------------------------------- sensor
class VignettingCfg(Strict):
    natural: bool = True
    #: optical vignetting: relative illumination 1 + a1 r^2 + a2 r^4 + ...,
    #: r = distance from the principal point / half the image diagonal (px)
    relative_illumination: list[float] = []


class RollingShutterCfg(Strict):
    line_time_us: NonNegFloat = 0.0


class SensorCfg(Strict):
    pixel_pitch_um: PositiveFloat = 3.45
    exposure_s: typed_union({"number": PositiveFloat, "string": Literal["auto"]}, "a number > 0 or 'auto'") = 0.01
    #: exposure "auto": this percentile of the electrons lands at this fraction of full well
    auto_exposure_percentile: Annotated[float, Field(gt=0, le=100)] = 99.0
    auto_exposure_fraction: Annotated[float, Field(gt=0, le=1)] = 0.8
    quantum_efficiency: Annotated[float, Field(gt=0, le=1)] = 0.6
    full_well_e: PositiveFloat = 10000.0
    read_noise_e: NonNegFloat = 2.0
    dark_current_e_per_s: NonNegFloat = 1.0
    prnu: Annotated[float, Field(ge=0, lt=1)] = 0.01
    dsnu_e: NonNegFloat = 0.5
    system_gain_dn_per_e: PositiveFloat = 0.4
    bit_depth: Annotated[int, Field(ge=1, le=16)] = 12
    black_level_dn: Annotated[int, Field(ge=0)] = 64
    cfa: Literal["RGGB", "BGGR", "GRBG", "GBRG", "none"] = "RGGB"
    fpn_seed: Annotated[int, Field(ge=0)] = 0
    #: spectral variant: colour-science camera name or a CSV file (nm, r, g, b)
    sensitivities: Optional[FileName] = None
    #: f-number of the camera equation for a pinhole or orthographic camera
    #: (default render.sensor.photometry.DEFAULT_F_NUMBER); a thin lens uses camera.lens.f_number
    f_number: Optional[PositiveFloat] = None
    #: lens transmittance T of the camera equation
    lens_transmittance: Annotated[float, Field(gt=0, le=1)] = 1.0
    #: false: the expected image (no shot, dark-current or read noise, no PRNU/DSNU pattern)
    noise: bool = True
    vignetting: VignettingCfg = VignettingCfg()
    rolling_shutter: RollingShutterCfg = RollingShutterCfg()


class IspCfg(Strict):
    demosaic: Literal["bilinear", "malvar2004", "menon2007"] = "malvar2004"
    white_balance: typed_union({"string": Literal["gray_world", "none"], "array": Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]},
                               "'gray_world', 'none' or three gains [r, g, b] > 0") = "gray_world"


class OutputsCfg(Strict):
    exr: bool = True
    png: bool = True
    raw: bool = True
    dng: bool = False
    metadata: bool = True


# ------------------------------------------------------------------- dataset
# frames, vary (uniform, log_uniform, normal, choice, orbit) and sweep
from .dataset.spec import DatasetCfg  # noqa: E402  (its own module: the sampling docs live there)


# ----------------------------------------------------------- depth of field
def _distinct(values):
    if len(set(values)) != len(values):
        raise ValueError(f"must not repeat a value (got {values})")
    return values


SweepList = Annotated[list[PositiveFloat], Field(min_length=1, max_length=16), AfterValidator(_distinct)]


class DofCfg(Strict):
    """``[dof]``: the depth-of-field sweep of ``render dof`` (see render.dof)."""

    f_numbers: SweepList
    focus_distances_m: SweepList
    #: names of emissive disks of the scene facing the camera; default: every emissive disk
    targets: Optional[Annotated[list[str], Field(min_length=1), AfterValidator(_distinct)]] = None
    #: circle of confusion for the near/far limits and the hyperfocal distance:
    #: on the sensor in mm, or in pixels (default: 1 px)
    coc_mm: Optional[PositiveFloat] = None
    coc_px: Optional[PositiveFloat] = None
    #: focus pull: frames rendered (shown forth and back), spp, f-number (default:
    #: the smallest of f_numbers), focus range (default: nearest to farthest target)
    gif_frames: Annotated[int, Field(ge=2, le=120)] = 24
    gif_spp: Annotated[int, Field(ge=1, le=1 << 16)] = 64
    gif_f_number: Optional[PositiveFloat] = None
    gif_focus_range_m: Optional[Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]] = None
    gif_frame_ms: Annotated[int, Field(ge=20, le=10_000)] = 100


class Config(Strict):
    name: Optional[str] = None
    seed: Annotated[int, Field(ge=0, lt=1 << 63)] = 0
    scene: SceneCfg
    camera: CameraCfg = CameraCfg()
    render: RenderCfg = RenderCfg()
    sensor: Optional[SensorCfg] = None
    isp: IspCfg = IspCfg()
    outputs: OutputsCfg = OutputsCfg()
    dataset: Optional[DatasetCfg] = None
    dof: Optional[DofCfg] = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v):
        if v is not None and (not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}", v) or v in (".", "..")):
            raise ValueError(f"must be a plain folder name (letters, digits, '.', '_', '-'; got {v!r})")
        return v


# ------------------------------------------------------------------ loading
def key_part(name: str) -> str:
    """One part of a dotted key as TOML writes it: bare, or quoted when it has other characters."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _dotted(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "literal[", "union[")) or (str(part).startswith("<") and str(part).endswith(">")):
            continue  # pydantic's labels of validator and union branches, not keys
        else:
            out += ("." if out else "") + key_part(str(part))
    return out


def join_key(prefix: str, key: str) -> str:
    """``join_key("objects[0]", "radius") == "objects[0].radius"``; indices attach without a dot."""
    if not prefix or not key:
        return prefix or key
    return prefix + key if key.startswith("[") else f"{prefix}.{key}"


def _short(value, limit=60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _message(err) -> str:
    kind, ctx, got = err["type"], err.get("ctx", {}), err.get("input")
    if isinstance(ctx.get("error"), KeyedError):  # a model validator's message says what it means
        return ctx["error"].message
    if kind == "greater_than":
        return f"must be > {ctx['gt']} (got {_short(got)})"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']} (got {_short(got)})"
    if kind == "less_than":
        return f"must be < {ctx['lt']} (got {_short(got)})"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']} (got {_short(got)})"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "literal_error" and ctx.get("expected", "").count(",") >= 8:  # a long list of names
        names = ctx["expected"].replace(" or ", ", ").split(", ")
        return f"unknown name (got {_short(got)}); one of {len(names)}: {', '.join(names[:8])}, ..."
    if kind == "missing":
        return "required key is missing"
    if kind == "finite_number":
        return f"must be a finite number (got {_short(got)})"
    if kind in ("too_short", "too_long"):
        return f"{err['msg'].split(' after validation')[0].lower()} (got {_short(got)})"
    msg = err["msg"].removeprefix("Value error, ")
    return f"{msg[0].lower()}{msg[1:]} (got {_short(got)})" if "got" not in msg else msg


def validation_items(exc: ValidationError) -> list[tuple[str, str]]:
    """``(dotted key, message)`` per pydantic error, one per key.

    A model validator that raises :class:`~render.errors.KeyedError` names a
    key below the model's own location.
    """
    items, seen = [], set()
    for err in exc.errors():
        key = _dotted(err["loc"])
        sub = err.get("ctx", {}).get("error")
        if isinstance(sub, KeyedError):
            key = join_key(key, sub.key)
        if key in seen:
            continue
        seen.add(key)
        items.append((key, _message(err)))
    return items


def validation_lines(path, exc: ValidationError, prefix: str = "") -> list[str]:
    """One ``file: key: message`` line per pydantic error."""
    return [f"{path}: {join_key(prefix, key)}: {message}" for key, message in validation_items(exc)]


def file_problem(path: Path) -> Optional[str]:
    """Why ``path`` cannot be read as a file (``None`` when it can be)."""
    try:
        if path.is_file():
            return None
        return "is not a file" if path.exists() else "no such file"
    except (OSError, ValueError) as e:  # name too long, NUL byte, ...
        return f"cannot be used as a file name ({getattr(e, 'strerror', None) or e})"


def set_dotted(data: dict, key: str, value) -> None:
    """Set ``data['a']['b']['c'] = value`` for ``key = 'a.b.c'``, creating tables."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise KeyedError(key, f"'{part}' is not a table")
        node = nxt
    node[parts[-1]] = value


def read_toml(path: Path) -> dict:
    """Parse a TOML file; unreadable, non-UTF-8 or malformed files are an InputError."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file")
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path}: cannot read ({getattr(e, 'strerror', None) or e})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}")
    except RecursionError:
        raise ConfigError(f"{path}: invalid TOML: nested too deeply")


class LoadedConfig:
    """A validated config with everything derived from it.

    Attributes
    ----------
    path : pathlib.Path
        The config file.
    cfg : Config
        The validated keys (paths resolved).
    raw : dict
        The TOML as parsed (with overrides applied), for dataset variation.
    camera : render.camera.model.CameraModel
        Intrinsics, extrinsics, distortion and lens, in SI units.
    scene : render.scene.description.Scene or None
        The scene description (``None`` for a Mitsuba ``.xml`` scene).
    """

    def __init__(self, path, cfg, raw, camera, scene):
        self.path, self.cfg, self.raw, self.camera, self.scene = path, cfg, raw, camera, scene

    @property
    def name(self) -> str:
        return self.cfg.name or self.path.stem


def validate_dict(path: Path, raw: dict) -> LoadedConfig:
    """Validate an already parsed config dict (see :func:`load_config`)."""
    from .camera.model import camera_from_config
    from .scene.loader import load_scene

    try:
        cfg = Config.model_validate(raw)
    except ValidationError as e:
        raise ConfigError(validation_lines(path, e))
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply")

    scene_path = Path(cfg.scene.file)
    if not scene_path.is_absolute():
        scene_path = (path.parent / scene_path).resolve()  # FileName has no NUL, so this cannot raise
    cfg.scene.file = str(scene_path)
    lines = []
    try:
        camera = camera_from_config(cfg)
    except KeyedError as e:
        lines.append(f"{path}: {e.key}: {e.message}")
        camera = None
    scene = None
    problem = file_problem(scene_path)
    if problem:
        lines.append(f"{path}: scene.file: {problem} '{scene_path}'")
    elif scene_path.suffix.lower() != ".xml":
        try:
            scene = load_scene(scene_path, cfg.scene.objects, overrides_file=path)
        except InputError as e:
            lines.extend(e.lines)
    elif cfg.scene.objects:
        lines.append(f"{path}: scene.objects: overrides need a scene in our TOML format, not Mitsuba XML")
    if (cfg.sensor is not None or cfg.outputs.dng) and camera is not None:
        lines.extend(f"{path}: {m}" for m in _sensor_checks(cfg, camera, path.parent))
    if cfg.dof is not None and camera is not None:
        from .dof.plan import config_problems

        lines.extend(f"{path}: {m}" for m in config_problems(cfg, camera, scene))
    if lines:
        raise ConfigError(lines)
    return LoadedConfig(path, cfg, raw, camera, scene)


def _sensor_checks(cfg: Config, camera, base: Path) -> list[str]:
    """Sensor settings that single keys cannot check; resolves a sensitivities CSV against ``base``."""
    from .sensor.channels import is_csv, load_sensitivities
    from .sensor.photometry import polynomial_minimum

    s = cfg.sensor
    if s is None:
        return ["outputs.dng: a DNG needs a [sensor] table (the raw mosaic comes from the sensor stage)"]
    out = []
    full_scale = (1 << s.bit_depth) - 1
    if s.black_level_dn >= full_scale:
        out.append(f"sensor.black_level_dn: must be below the ADC's full scale {full_scale} DN for {s.bit_depth} bits (got {s.black_level_dn})")
    if cfg.outputs.dng and s.cfa == "none":
        out.append("outputs.dng: a DNG needs a Bayer CFA (sensor.cfa is 'none'); the raw TIFF holds the monochrome mosaic")
    if s.f_number is not None and camera.model == "thin_lens":
        out.append("sensor.f_number: a thin lens's f-number is camera.lens.f_number; sensor.f_number is for pinhole and orthographic cameras")
    if s.vignetting.relative_illumination:
        low, r = polynomial_minimum(camera, s.vignetting.relative_illumination)
        if not low > 0:
            out.append(f"sensor.vignetting.relative_illumination: the polynomial falls to {low:.4g} at r = {r:.3g} inside the image: relative illumination must stay > 0")
    if s.sensitivities is not None:
        if cfg.render.variant != "llvm_ad_spectral":
            out.append("sensor.sensitivities: only the llvm_ad_spectral variant uses spectral sensitivities")
        else:
            if is_csv(s.sensitivities) and not Path(s.sensitivities).is_absolute():
                s.sensitivities = str((base / s.sensitivities).resolve())
            try:
                load_sensitivities(s.sensitivities)
            except KeyedError as e:
                out.append(f"{e.key}: {e.message}")
    return out


def load_config(path, overrides: Optional[dict] = None) -> LoadedConfig:
    """Read, validate and derive a config file.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML config.
    overrides : dict, optional
        Dotted keys to set after parsing (the CLI's ``--spp`` and ``--seed``).

    Raises
    ------
    ConfigError
        With one ``file: key: message`` line per problem.
    """
    path = Path(path)
    raw = read_toml(path)
    try:
        return validate_with(path, raw, overrides or {})
    except RecursionError:  # arrays or inline tables nested deeper than the checks can follow
        raise ConfigError(f"{path}: nested too deeply")


def validate_with(path: Path, raw: dict, values: dict) -> LoadedConfig:
    """Validate a copy of the parsed config ``raw`` with the dotted ``values`` set.

    Raises
    ------
    ConfigError
        A value that cannot be set (its parent is not a table) or any
        problem :func:`validate_dict` finds.
    """
    if values:
        raw = copy.deepcopy(raw)
        for key, value in values.items():
            try:
                set_dotted(raw, key, value)
            except KeyedError as e:
                raise ConfigError(f"{path}: {e.key}: {e.message}")
    return validate_dict(path, raw)
