"""What every demonstration shares: its config, its cameras, its renders, its table.

A demonstration is a module of :mod:`render.demo` with

* ``NAME`` and ``CONCEPT`` (the line of ``render demo --list``);
* ``Cfg``, the schema of its ``[demo]`` table (a :class:`DemoCfg`);
* ``prepare(ctx) -> plan``: every check that can be made before rendering
  (it raises :class:`~render.errors.ConfigError` with ``file: key: message``
  lines, so that an impossible demonstration writes nothing);
* ``run(ctx, plan, progress) -> Outcome``: render, measure, draw.

:func:`load` reads ``configs/demos/NAME.toml`` (or any file) into a
:class:`DemoContext`: the frame config validated like any other (with the
``[demo] quick`` overrides applied for ``--quick``), the ``[demo]`` table
validated by the demo's schema. :meth:`DemoContext.variant` derives the
configs of the demo's cameras (another focal length, another k1, another
camera model, another scene) from the same file, so that a value the demo
sets is validated exactly as if the user had written it, and a problem is
reported under the demo's own key. :func:`render_all` renders a list of
them with as few compiled kernels as their sizes and models allow.
"""

from __future__ import annotations

import copy
import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Callable, Optional

from pydantic import Field, ValidationError, field_validator

from ..config import validate_frame
from ..errors import ConfigError, KeyedError
from ..validation import FileName, Strict, Vec3, read_toml, set_dotted, validation_lines

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..config import LoadedConfig
    from ..frame import Frame

#: the columns of ``measured.csv`` (DESIGN.md, "Demonstrations")
CSV_COLUMNS = ["quantity", "predicted", "measured", "error", "unit"]
#: file names of a demonstration's outputs
FIGURE, TABLE, ANIMATION = "figure.png", "measured.csv", "animation.gif"


class DemoCfg(Strict):
    """Keys every ``[demo]`` table has.

    ``quick`` holds dotted config keys and the values ``--quick`` gives
    them (a smaller image, fewer samples), e.g.
    ``quick = { "camera.width" = 320, "camera.height" = 213, "render.spp" = 16 }``;
    keys under ``demo.`` change the demo's own keys.
    """

    quick: dict[str, Any] = Field(default_factory=dict)

    @field_validator("quick")
    @classmethod
    def _dotted_keys(cls, v):
        for key in v:
            parts = key.split(".")
            if not all(parts) or key in ("demo", "demo.quick") or key.startswith("demo.quick."):
                raise ValueError(f"keys must be dotted config keys such as 'camera.width' (got {key!r})")
        return v


class PictureCfg(DemoCfg):
    """``[demo]`` keys of a demonstration that also renders a photograph of a recognisable scene.

    The photograph is the demo's camera (its intrinsics, lens, sensor) in
    another scene file, from a pose of its own.
    """

    #: the photograph's scene file (relative to the config file)
    picture_scene: Optional[FileName] = None
    #: where its camera stands and looks (default: the config's own pose)
    picture_position: Optional[Vec3] = None
    picture_look_at: Optional[Vec3] = None
    #: samples per pixel of the photograph (default render.spp)
    picture_spp: Optional[Annotated[int, Field(ge=1, le=1 << 16)]] = None


def picture_problems(cfg: PictureCfg) -> list[str]:
    """``key: message`` for inconsistent photograph keys."""
    if (cfg.picture_position is None) != (cfg.picture_look_at is None):
        return ["demo.picture_look_at: give picture_position and picture_look_at together (or neither: the config's pose)"]
    return []


@dataclass(frozen=True)
class Row:
    """One line of ``measured.csv``.

    Attributes
    ----------
    quantity : str
        What is compared, in words (with its setting: "horizontal field of view, 24 mm").
    predicted : float
        The textbook formula's value.
    measured : float
        Measured on the rendered pixels.
    unit : str
    tolerance : float
        Largest ``|measured - predicted|`` the demo accepts (same unit); each
        demo module says where it comes from.
    """

    quantity: str
    predicted: float
    measured: float
    unit: str
    tolerance: float

    @property
    def error(self) -> float:
        """``measured - predicted``."""
        return self.measured - self.predicted

    @property
    def ok(self) -> bool:
        return math.isfinite(self.measured) and abs(self.error) <= self.tolerance


@dataclass
class Outcome:
    """What a demonstration's ``run`` made (nothing written yet).

    Attributes
    ----------
    rows : list of Row
    figure : matplotlib.figure.Figure
        Saved as ``figure.png``.
    line : str
        The one printed line after ``NAME: concept:`` (prediction, measurement, error).
    animation : tuple or None
        ``(pictures, captions, frame_ms)`` for ``animation.gif``: a list of
        (H, W, 3) uint8 pictures, a caption each, the display time of a frame.
    files : dict of pathlib.Path
        Files the demonstration wrote itself (``render demo dof``: the
        files of ``render dof``).
    """

    rows: list
    figure: Figure
    line: str
    animation: Optional[tuple] = None
    files: dict = field(default_factory=dict)


@dataclass
class DemoContext:
    """A demonstration's config, loaded and validated.

    Attributes
    ----------
    name : str
        The demo's name.
    path : pathlib.Path
        The config file (error lines name it; relative names resolve against its folder).
    raw : dict
        The parsed TOML (not modified).
    values : dict
        Dotted keys set on every config of the run (``[demo] quick`` under ``--quick``).
    quick : bool
    loaded : render.config.LoadedConfig
        The config itself, as ``render image`` would render it (with ``values``).
    cfg : DemoCfg
        The validated ``[demo]`` table (the demo's own schema).
    out : pathlib.Path or None
        The output folder (a demo that writes files of its own writes them there).
    """

    name: str
    path: Path
    raw: dict
    values: dict
    quick: bool
    loaded: LoadedConfig
    cfg: DemoCfg
    out: Optional[Path] = None

    def key_line(self, key: str, message: str) -> str:
        """``file: key: message``."""
        return f"{self.path}: {key}: {message}"

    def variant(self, values: Optional[dict] = None, edit: Optional[Callable[[dict], None]] = None,
                keys: Optional[dict[str, str]] = None) -> LoadedConfig:
        """The config with some keys changed by the demo, validated like any config.

        Parameters
        ----------
        values : dict, optional
            Dotted config key -> value (e.g. ``{"camera.focal_length_mm": 24.0}``).
        edit : callable, optional
            ``edit(raw)`` changes a copy of the parsed TOML in place first
            (to remove keys, e.g. a perspective camera's intrinsics for an
            orthographic one).
        keys : dict, optional
            Config key -> the demo key that set it: a problem with that config
            key is reported under the demo key (``camera.focal_length_mm`` ->
            ``demo.focal_lengths_mm[2]``).

        Raises
        ------
        ConfigError
        """
        raw = copy.deepcopy(self.raw)
        if edit is not None:
            edit(raw)
        try:
            return validate_frame(self.path, raw, {**self.values, **(values or {})})
        except ConfigError as e:
            raise ConfigError([_rename(line, self.path, keys or {}) for line in e.lines])


def picture_variant(ctx: DemoContext, values: Optional[dict] = None, edit: Optional[Callable[[dict], None]] = None,
                    keys: Optional[dict[str, str]] = None) -> LoadedConfig:
    """The photograph's config (:class:`PictureCfg`): the demo's camera in ``picture_scene`` from ``picture_position``.

    ``values``, ``edit`` and ``keys`` as for :meth:`DemoContext.variant`
    (applied before the photograph's own keys).
    """
    cfg = ctx.cfg

    def both(raw):
        if edit is not None:
            edit(raw)
        raw["scene"] = {"file": cfg.picture_scene}
        if cfg.picture_position is not None:
            camera = raw["camera"]
            for k in ("R", "t"):
                camera.pop(k, None)
            camera["position"], camera["look_at"] = cfg.picture_position, cfg.picture_look_at

    values = dict(values or {})
    if cfg.picture_spp is not None:
        values["render.spp"] = cfg.picture_spp
    keys = {**(keys or {}), "scene.file": "demo.picture_scene", "render.spp": "demo.picture_spp",
            "camera.position": "demo.picture_position", "camera.look_at": "demo.picture_look_at"}
    return ctx.variant(values, edit=both, keys=keys)


def _rename(line: str, path: Path, keys: dict[str, str]) -> str:
    """``line`` with a config key the demo set replaced by the demo's key."""
    head = f"{path}: "
    if not line.startswith(head):
        return line
    key, sep, message = line[len(head):].partition(": ")
    for config_key, demo_key in keys.items():
        if key == config_key or config_key.startswith((key + ".", key + "[")):
            return f"{head}{demo_key}: {message}"
        if key.startswith((config_key + ".", config_key + "[")):
            return f"{head}{demo_key}: {key}: {message}"
    return line


def load(name: str, module: Any, path: str | Path, quick: bool = False) -> DemoContext:
    """Read and validate a demonstration's config.

    Parameters
    ----------
    name : str
        The demo (error lines and the context carry it).
    module : module
        The demo's module (its ``Cfg``).
    path : path-like
        The TOML file.
    quick : bool
        Apply ``[demo] quick``.

    Raises
    ------
    ConfigError
        One ``file: key: message`` line per problem of the frame config and
        of the ``[demo]`` table.
    """
    path = Path(path)
    raw = read_toml(path)
    table = raw.get("demo", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: demo: must be a table (got {table!r})")
    lines = []
    try:
        base = DemoCfg.model_validate({"quick": table.get("quick", {})})
    except ValidationError as e:
        raise ConfigError(validation_lines(path, e, prefix="demo"))
    frame_values, demo_values = {}, {}
    if quick:
        for key, value in base.quick.items():
            (demo_values if key.startswith("demo.") else frame_values)[key] = value
    table = copy.deepcopy(table)
    for key, value in demo_values.items():
        try:
            set_dotted(table, key[len("demo."):], value)
        except KeyedError as e:
            lines.append(f"{path}: demo.quick: {e.key}: {e.message}")
    cfg = None
    try:
        cfg = module.Cfg.model_validate(table)
    except ValidationError as e:
        lines.extend(validation_lines(path, e, prefix="demo"))
    loaded = None
    try:
        loaded = validate_frame(path, raw, frame_values)
    except ConfigError as e:
        lines.extend(e.lines)
    if lines:
        raise ConfigError(lines)
    return DemoContext(name, path, raw, frame_values, quick, loaded, cfg)


def find_object(scene, name: str, key: str, where: str = "the scene") -> tuple[Any, Optional[str]]:
    """``(object, None)`` for the scene object ``name``, or ``(None, problem)``: the line naming ``key`` when there is none."""
    try:
        return scene.object(name), None
    except KeyError:
        return None, f"{key}: no object named {name!r} in {where}"


def raise_problems(problems: list[str], ctx: DemoContext) -> None:
    """Raise the ``key: message`` problems of a plan as one ConfigError (if any)."""
    if problems:
        raise ConfigError([f"{ctx.path}: {p}" for p in problems])


def render_all(loadeds: list[LoadedConfig], progress: Optional[Callable[[int, int], None]] = None, first_index: int = 0,
               done_before: int = 0, total: Optional[int] = None) -> list[Frame]:
    """Render configs of one scene file into frames, one compiled kernel per image size and model.

    Consecutive configs whose kernels can be covered by one
    (:meth:`~render.engine.kernel.KernelSpec.covering`: same size, model,
    variant, ...) share one loaded scene; frame ``k`` of the list takes the
    seeds of frame index ``first_index + k``.

    Parameters
    ----------
    loadeds : list of LoadedConfig
        Configs of the same scene file (objects may differ only in their pose).
    progress : callable, optional
        ``progress(done, total)`` after each frame.
    first_index : int
    done_before, total : int
        For a progress count that spans several calls.
    """
    from ..engine.kernel import KernelSpec
    from ..frame import FramePipeline

    total = len(loadeds) + done_before if total is None else total
    groups, specs = [], []
    for k, loaded in enumerate(loadeds):
        spec = KernelSpec.of(loaded)
        if groups and loaded.cfg.scene.file == loadeds[groups[-1][0]].cfg.scene.file:
            try:
                specs[-1] = specs[-1].covering(spec)
                groups[-1].append(k)
                continue
            except ValueError:
                pass
        groups.append([k])
        specs.append(spec)
    frames: list = [None] * len(loadeds)
    done = done_before
    for group, spec in zip(groups, specs):
        pipeline = FramePipeline(loadeds[group[0]], spec)
        for k in group:
            frames[k] = pipeline.frame(loadeds[k], first_index + k)
            done += 1
            if progress:
                progress(done, total)
    return frames


def csv_text(rows: list[Row]) -> str:
    """``measured.csv``: :data:`CSV_COLUMNS`, floats with 9 significant digits."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow([r.quantity, format(r.predicted, ".9g"), format(r.measured, ".9g"), format(r.error, ".9g"), r.unit])
    return buf.getvalue()


def read_csv(path: str | Path) -> list[dict]:
    """The rows of a ``measured.csv`` as dicts (floats parsed)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("predicted", "measured", "error"):
            r[k] = float(r[k])
    return rows
