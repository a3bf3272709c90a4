"""A frame's config: its tables assembled, validated and derived.

The keys are the contract of ``DESIGN.md``; each stage declares its own
(:mod:`render.scene.config`, :mod:`render.camera.config`,
:mod:`render.engine.config`, :mod:`render.sensor.config`,
:mod:`render.isp.config`, :mod:`render.io.config`). :func:`validate_frame`
validates every key, resolves relative paths against the config file's folder,
derives the camera (so that physically impossible optics are refused here,
not in the renderer), loads the scene description and runs the checks that
span stages. Every problem is one line ``file: dotted.key: message`` in a
:class:`~render.errors.ConfigError`.

The tables of the commands above a frame (``[dataset]``, ``[dof]``,
``[demo]``) are validated by their own packages (:func:`render.api.load_config` does it for
a whole file); here they are only required to be tables.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from pathlib import Path
from typing import Annotated, Any, Optional

import numpy as np
from pydantic import Field, ValidationError, field_validator

from .camera.config import CameraCfg, LensCfg
from .camera.extrinsics import check_rotation
from .camera.model import CameraModel, camera_from_config
from .engine.config import MAX_SPP, RenderCfg
from .engine.tiles import plan_tiles
from .errors import ConfigError, InputError, KeyedError
from .io.config import OutputsCfg
from .isp.config import IspCfg
from .rig import RIG_KEYS, RigCamera, RigCfg, body_pose, mount, rectified_baseline
from .scene.config import SceneCfg
from .scene.description import Scene
from .scene.loader import load_scene
from .scene.mitsuba_xml import XmlScene, max_depth_problem, read_xml, sensor_camera
from .sensor.config import SensorCfg, sensor_problems
from .validation import Mat3, Strict, Vec3, file_problem, set_dotted, validation_lines

#: tables validated by the command that uses them, not by the frame
COMMAND_TABLES = ("dataset", "dof", "demo", "sequence")


class Config(Strict):
    """Every key of a frame config (the command tables as plain tables)."""

    name: Optional[str] = None
    seed: Annotated[int, Field(ge=0, lt=1 << 63)] = 0
    scene: SceneCfg
    camera: CameraCfg = CameraCfg()
    render: RenderCfg = RenderCfg()
    sensor: Optional[SensorCfg] = None
    isp: IspCfg = IspCfg()
    outputs: OutputsCfg = OutputsCfg()
    dataset: Optional[dict[str, Any]] = None
    dof: Optional[dict[str, Any]] = None
    #: the keys of a lecture demonstration (render.demo; validated by ``render demo``)
    demo: Optional[dict[str, Any]] = None
    #: several cameras instead of [camera] (render.rig); validated per camera
    rig: Optional[dict[str, Any]] = None
    #: frames in time with camera and object keyframes (render.sequence; validated by ``render sequence``)
    sequence: Optional[dict[str, Any]] = None
    #: an event camera on a sequence (render.events; validated by ``render sequence``)
    events: Optional[dict[str, Any]] = None
    #: assets dropped or scattered per frame (render.placement; checked against the scene by render.dataset.placed);
    #: replaces the scene file's [placement], if it has one (placement_of)
    placement: Optional[dict[str, Any]] = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v):
        if v is not None and (not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}", v) or v in (".", "..")):
            raise ValueError(f"must be a plain folder name (letters, digits, '.', '_', '-'; got {v!r})")
        return v


class LoadedConfig:
    """A validated frame config with everything derived from it.

    Attributes
    ----------
    path : pathlib.Path
        The config file (relative names in it resolve against its folder).
    cfg : Config
        The validated keys (paths resolved).
    raw : dict
        The TOML as parsed (with overrides applied), for dataset variation.
    camera : render.camera.model.CameraModel
        Intrinsics, extrinsics, distortion and lens, in SI units.
    scene : render.scene.description.Scene or None
        The scene description (``None`` for a Mitsuba ``.xml`` scene).
    xml : render.scene.mitsuba_xml.XmlScene or None
        A Mitsuba ``.xml`` scene as parsed (integrator, sensor, objects).
    dof, dataset : pydantic model or None
        The ``[dof]`` and ``[dataset]`` tables once their command (or
        :func:`render.api.load_config`) has validated them.
    rig : list of render.rig.RigCamera or None
        A ``[rig]`` config's cameras, each with its own frame config; the
        rig's own ``cfg``, ``camera`` and ``scene`` are its first camera's.
    sequence : render.sequence.plan.SequencePlan or None
        A ``[sequence]`` config's frames (this config is then one of them:
        frame 0 from :func:`render.api.load_config`).
    placement : render.dataset.placed.Pool or None
        The ``[placement]`` (the config's, else its scene file's:
        :attr:`placement_table`) checked against the scene
        (:func:`render.api.load_config`), for ``render image`` (frame 0).
    """

    def __init__(self, path: Path, cfg: Config, raw: dict, camera: CameraModel, scene: Optional[Scene]):
        self.path, self.cfg, self.raw, self.camera, self.scene = path, cfg, raw, camera, scene
        self.xml: Optional[XmlScene] = None
        self.dof = None
        self.dataset = None
        self.rig = None
        self.sequence = None
        self.placement = None

    @property
    def name(self) -> str:
        """Output folder name: ``name``, or the config file's stem."""
        return self.cfg.name or self.path.stem

    @property
    def exposure_s(self) -> float:
        """Row exposure (seconds) the camera's ray times span; 0 without a sensor or before "auto" is chosen."""
        s = self.cfg.sensor
        return s.exposure_s if s is not None and isinstance(s.exposure_s, float) else 0.0

    @property
    def line_time_s(self) -> float:
        """Rolling-shutter delay between rows (seconds); 0 is a global shutter."""
        s = self.cfg.sensor
        return s.rolling_shutter.line_time_us * 1e-6 if s is not None else 0.0

    def with_camera(self, camera: CameraModel) -> "LoadedConfig":
        """A copy that renders through ``camera`` (same scene, keys and tables)."""
        out = copy.copy(self)
        out.camera = camera
        return out

    @property
    def placement_table(self) -> Optional[tuple[Path, dict]]:
        """The ``[placement]`` this config places and the file it is written in (:func:`placement_of`)."""
        return placement_of(self.path, self.cfg, self.scene)

    def with_scene(self, scene: Scene) -> "LoadedConfig":
        """A copy whose scene description is ``scene`` (a frame's placed objects added to the scene file's).

        A rig's cameras see one scene: each camera's config gets ``scene`` too.
        """
        out = copy.copy(self)
        out.scene = scene
        if self.rig is not None:
            out.rig = [dataclasses.replace(c, loaded=c.loaded.with_scene(scene)) for c in self.rig]
        return out

    def with_exposure(self, exposure_s: float) -> "LoadedConfig":
        """A copy whose ``sensor.exposure_s`` is ``exposure_s`` (an automatic exposure, chosen)."""
        out = copy.copy(self)
        out.cfg = self.cfg.model_copy(update={"sensor": self.cfg.sensor.model_copy(update={"exposure_s": exposure_s})})
        return out


#: the shipped prescriptions (lenses/ at the top of the repository)
SHIPPED_LENSES = Path(__file__).resolve().parents[1] / "lenses"


def prescription_path(config_path: Path, value: str) -> Path:
    """Where ``camera.lens.prescription`` points: relative to the config's folder, else a shipped lens.

    ``"lenses/double_gauss_50mm.zmx"`` or ``"double_gauss_50mm.zmx"`` finds the
    file under :data:`SHIPPED_LENSES` when the config's folder has no such file.
    """
    given = Path(value)
    if given.is_absolute():
        return given
    local = (Path(config_path).parent / given).resolve()
    if local.exists():
        return local
    shipped = SHIPPED_LENSES / (given.relative_to("lenses") if given.parts[:1] == ("lenses",) else given)
    return shipped if shipped.exists() else local


def placement_of(path: Path, cfg: Config, scene: Optional[Scene]) -> Optional[tuple[Path, dict]]:
    """The ``[placement]`` a frame places and the file it is written in: the config's own, else its scene file's.

    A config's ``[placement]`` replaces its scene file's whole (no key is
    merged: a placement's keys are one arrangement), as ``[scene.objects]``
    changes what the scene file says. Relative ``assets`` resolve against
    the folder of the file returned, and its error lines name it.

    Returns
    -------
    (file, table) or None
        ``None``: the frame places nothing.
    """
    if cfg.placement is not None:
        return path, cfg.placement
    if scene is not None and scene.placement is not None:
        return Path(scene.path), scene.placement
    return None


def validate_frame(path: Path, raw: dict, values: Optional[dict] = None, in_rig: bool = False) -> LoadedConfig:
    """Validate a parsed frame config, with the dotted ``values`` set on a copy first.

    Parameters
    ----------
    path : pathlib.Path
        The config file: error lines name it, relative paths resolve against its folder.
    raw : dict
        The parsed TOML (not modified).
    values : dict, optional
        Dotted key -> value (the CLI's ``--spp``, a dataset frame's samples).
    in_rig : bool
        ``raw`` is one camera of a ``[rig]`` (rig-only outputs allowed).

    Raises
    ------
    ConfigError
        One ``file: key: message`` line per problem.
    """
    if values:
        raw = copy.deepcopy(raw)
        for key, value in values.items():
            try:
                set_dotted(raw, key, value)
            except KeyedError as e:
                raise ConfigError(f"{path}: {e.key}: {e.message}")
    try:
        cfg = Config.model_validate(raw)
    except ValidationError as e:
        raise ConfigError(validation_lines(path, e))
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply")

    if cfg.rig is not None:
        return _validate_rig(path, raw)
    scene_path = Path(cfg.scene.file)
    if not scene_path.is_absolute():
        scene_path = (path.parent / scene_path).resolve()  # FileName has no NUL, so this cannot raise
    cfg.scene.file = str(scene_path)
    lines = []
    is_xml = scene_path.suffix.lower() == ".xml"
    scene_problem = file_problem(scene_path)
    xml, xml_lines = None, []
    if is_xml and not scene_problem:
        try:
            xml = read_xml(path, scene_path)
        except ConfigError as e:
            xml_lines = e.lines
    camera_ok = True  # the camera can be derived (a sensor to adopt was read)
    if cfg.camera.from_scene:
        camera_ok = False
        if not is_xml:
            lines.append(f"{path}: camera.from_scene: adopts a Mitsuba XML scene's <sensor>; '{scene_path}' is not an .xml scene")
        elif xml is not None:
            try:
                cfg, camera_ok = _adopt_sensor(path, cfg, xml), True
            except ConfigError as e:
                lines.extend(e.lines)
    lens = cfg.camera.lens
    if lens is not None and lens.prescription is not None:
        lens.prescription = str(prescription_path(path, lens.prescription))
        problem = file_problem(Path(lens.prescription))
        if problem:
            lines.append(f"{path}: camera.lens.prescription: {problem} '{lens.prescription}'")
            camera_ok = False
    camera = None
    if camera_ok:
        try:
            camera = camera_from_config(cfg)
        except KeyedError as e:
            lines.append(f"{path}: {e.key}: {e.message}")
        except InputError as e:  # a prescription that cannot be read or cannot form an image
            lines.extend(e.lines)
    scene = None
    if scene_problem:
        lines.append(f"{path}: scene.file: {scene_problem} '{scene_path}'")
    elif not is_xml:
        try:
            scene = load_scene(scene_path, cfg.scene.objects, overrides_file=path, lights=cfg.scene.lights, environment=cfg.scene.environment,
                               lights_on=cfg.scene.lights_on)
        except InputError as e:
            lines.extend(e.lines)
    elif xml is None:
        lines.extend(xml_lines)
    else:
        depth_problem = max_depth_problem(xml, "max_depth" in cfg.render.model_fields_set)
        if depth_problem:
            lines.append(f"{path}: render.max_depth: {depth_problem}")
    for table in ("objects", "lights", "environment", "lights_on"):
        if is_xml and not scene_problem and getattr(cfg.scene, table) not in (None, {}):
            lines.append(f"{path}: scene.{table}: overrides need a scene in our TOML format, not Mitsuba XML")
    if camera is not None:
        try:
            plan_tiles(camera.width, camera.height, cfg.render.largest_pass_spp, cfg.render.memory_gb)
        except KeyedError as e:
            lines.append(f"{path}: {e.key}: {e.message}")
    if cfg.outputs.disparity and not in_rig:
        lines.append(f"{path}: outputs.disparity: needs a [rig] of two rectified pinhole cameras")
    if cfg.events is not None and cfg.sequence is None:
        lines.append(f"{path}: events: an event camera needs a [sequence] (its events are in time)")
    if cfg.outputs.flow and cfg.sequence is None:
        lines.append(f"{path}: outputs.flow: optical flow is to the neighbouring frames of a [sequence]")
    if cfg.outputs.object_masks and scene_path.suffix.lower() == ".xml":
        lines.append(f"{path}: outputs.object_masks: object labels and masks need a scene in our TOML format "
                     "(its objects carry their poses and shapes); a Mitsuba XML scene has none")
    if cfg.outputs.mc_error and cfg.render.spp != "auto":
        lines.append(f"{path}: outputs.mc_error: the Monte Carlo error is estimated from the passes of render.spp = 'auto' (got spp = {cfg.render.spp})")
    diffraction = cfg.camera.lens is not None and cfg.camera.lens.diffraction
    if (cfg.sensor is not None or cfg.outputs.dng or diffraction) and camera is not None:
        problems = sensor_problems(cfg.sensor, camera, cfg.render.variant, cfg.outputs.dng, path.parent, diffraction)
        lines.extend(f"{path}: {m}" for m in problems)
    if lines:
        raise ConfigError(lines)
    loaded = LoadedConfig(path, cfg, raw, camera, scene)
    loaded.xml = xml
    return loaded


#: [camera] keys the scene's sensor gives when camera.from_scene is true
SENSOR_KEYS = ("width", "height", "fx", "fy", "cx", "cy", "skew", "focal_length_mm", "sensor_width_mm", "fov_deg",
               "metres_per_pixel", "position", "look_at", "up", "R", "t")


def _adopted_lens(path: Path, lens: Optional[LensCfg], adopted: dict) -> LensCfg:
    """``[camera.lens]`` of an adopted ``thinlens`` sensor: its focus, and ``f_number = f / (2 aperture_radius)``.

    Mitsuba's thin lens has an aperture but no focal length; ours needs one
    (the f-number sets the sensor's irradiance, docs/sensor.md): it is
    ``camera.lens.focal_length_mm``, which the config must give.
    """
    given = [k for k in ("f_number", "focus_distance_m", "prescription") if lens is not None and getattr(lens, k) is not None]
    if given:
        raise ConfigError(f"{path}: camera.lens.{given[0]}: conflicts with camera.from_scene (the scene's thinlens sensor gives it)")
    if lens is None or lens.focal_length_mm is None:
        raise ConfigError(f"{path}: camera.lens.focal_length_mm: required to adopt the scene's thinlens sensor: Mitsuba's thin lens has an "
                          f"aperture ({adopted['aperture_radius_m']:g} m radius) but no focal length, and the f-number is f / aperture diameter")
    f_m = lens.focal_length_mm * 1e-3
    return lens.model_copy(update={"f_number": f_m / (2.0 * adopted["aperture_radius_m"]), "focus_distance_m": adopted["focus_distance_m"]})


def _adopt_sensor(path: Path, cfg: Config, xml: XmlScene) -> Config:
    """``cfg`` with the camera's size, intrinsics and pose (and render.sampler, render.spp unless set) from the XML's sensor."""
    given = [k for k in SENSOR_KEYS if k in cfg.camera.model_fields_set]
    if given:
        raise ConfigError([f"{path}: camera.{k}: conflicts with camera.from_scene (the scene's <sensor> gives it)" for k in given])
    s = sensor_camera(path, xml)
    model = "thin_lens" if s["thin_lens"] else "pinhole"
    if "model" in cfg.camera.model_fields_set and cfg.camera.model != model:
        raise ConfigError(f"{path}: camera.model: the scene's <sensor type=\"{xml.sensor.type}\"> adopted by camera.from_scene "
                          f"is a {model} camera (got {cfg.camera.model!r})")
    update = {k: s[k] for k in ("width", "height", "fx", "R", "t")}
    update["model"] = model
    if s["thin_lens"]:
        update["lens"] = _adopted_lens(path, cfg.camera.lens, s["thin_lens"])
    camera = cfg.camera.model_copy(update=update)
    update = {}
    if "spp" not in cfg.render.model_fields_set:
        if not 1 <= s["spp"] <= MAX_SPP:
            raise ConfigError(f"{path}: camera.from_scene: the scene's sampler has sample_count {s['spp']} (render.spp takes 1..{MAX_SPP})")
        update["spp"] = s["spp"]
    if "sampler" not in cfg.render.model_fields_set:
        if s["sampler"] is None:
            raise ConfigError(f"{path}: camera.from_scene: the scene's <sampler type=\"{s['sampler_type']}\"> is not one render.sampler "
                              "takes: set render.sampler")
        update["sampler"] = s["sampler"]
    return cfg.model_copy(update={"camera": camera, "render": cfg.render.model_copy(update=update)})


class _RigMount(Strict):
    """The rig keys of one ``[[rig.cameras]]`` table (the rest are ``[camera]`` keys)."""

    name: str
    R_rig: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    t_rig: Vec3
    sensor: Optional[dict[str, Any]] = None


def _validate_rig(path: Path, raw: dict) -> LoadedConfig:
    """A ``[rig]`` config: every camera validated as a frame config of its own (render.rig)."""
    if "camera" in raw:
        raise ConfigError(f"{path}: rig: a config has either [camera] or [rig], not both")
    try:
        rig = RigCfg.model_validate(raw["rig"])
    except ValidationError as e:
        raise ConfigError(validation_lines(path, e, prefix="rig"))
    lines = []
    try:
        R_body, t_body = body_pose(rig)
    except KeyedError as e:
        raise ConfigError(f"{path}: {e.key}: {e.message}")
    cameras = []
    for i, table in enumerate(rig.cameras):
        key = f"rig.cameras[{i}]"
        try:
            m = _RigMount.model_validate({k: table[k] for k in RIG_KEYS if k in table})
            check_rotation(m.R_rig, key=f"{key}.R_rig")
        except ValidationError as e:
            lines.extend(validation_lines(path, e, prefix=key))
            continue
        except KeyedError as e:
            lines.append(f"{path}: {e.key}: {e.message}")
            continue
        R_rig, t_rig = np.array(m.R_rig, float), np.array(m.t_rig, float)
        R, t = mount(R_body, t_body, R_rig, t_rig)
        sub = {k: v for k, v in raw.items() if k != "rig"}
        sub["camera"] = {**{k: v for k, v in table.items() if k not in RIG_KEYS}, "R": R.tolist(), "t": t.tolist()}
        if m.sensor is not None:
            sub["sensor"] = {**raw.get("sensor", {}), **m.sensor}
        try:
            cameras.append(RigCamera(m.name, R_rig, t_rig, validate_frame(path, sub, in_rig=True)))
        except ConfigError as e:
            for line in e.lines:
                line = line.replace(f"{path}: camera.", f"{path}: {key}.").replace(f"{path}: camera:", f"{path}: {key}:")
                if m.sensor is not None and any(line.startswith(f"{path}: sensor.{k}") for k in m.sensor):
                    line = line.replace(f"{path}: sensor.", f"{path}: {key}.sensor.")
                if line not in lines:
                    lines.append(line)
    if not lines and cameras[0].loaded.cfg.outputs.disparity and (len(cameras) != 2 or rectified_baseline(*cameras) is None):
        lines.append(f"{path}: outputs.disparity: needs a rig of two rectified pinhole cameras (same K, no distortion or "
                     "relative rotation, the second camera to the right along x)")
    if lines:
        raise ConfigError(lines)
    first = cameras[0].loaded
    loaded = LoadedConfig(path, first.cfg, raw, first.camera, first.scene)
    loaded.xml = first.xml
    loaded.rig = cameras
    return loaded
