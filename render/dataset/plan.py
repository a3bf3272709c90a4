"""From a dataset config to validated frames.

:func:`plan_dataset` reads the config, validates the ``[dataset]`` table and
the rest of the keys, then builds and validates every frame's config (the
frame config with that frame's sampled values set) before anything is
rendered: an invalid sampled value is reported with its key and its frame.
Frames are identified by their index alone; their values are recomputed
from ``(seed, index)`` wherever they are needed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from pydantic import ValidationError

from ..config import Config, LoadedConfig, validate_frame
from ..engine.kernel import COMPILED_KEYS, KernelSpec
from ..errors import ConfigError, KeyedError
from ..scene.asset_import import sha256_of
from ..scene.assets import scene_problems
from ..validation import key_part, read_toml, validation_lines
from . import sampling, views
from .placed import Pool, pool_of
from .placed_materials import PlacedMaterials, is_placed_key
from .placed_materials import check as check_placed_materials
from .scene_diff import light_changes, object_changes
from .spec import DatasetCfg

#: keys a dataset cannot vary, and why (a key, its parents and children are refused):
#: what the kernel compiles, and what a dataset holds fixed by its nature
FIXED_KEYS = {
    **COMPILED_KEYS,
    "scene.file": "the scene is loaded once per worker: make one dataset per scene",
    "rig.cameras": "a rig's cameras are compiled into their kernels: make one dataset per rig",
    "seed": "every frame already has its own seed, SeedSequence([seed, frame])",
    "name": "the dataset has one name",
    "outputs": "every frame writes the same outputs",
    "dataset": "the dataset table cannot vary itself",
    "placement": "the placement is redone in every frame from the frame's seed: its keys are its distributions "
                 "(its objects' materials vary as placement.groups.<name>.material.<field>)",
}
#: how many frames' problems to list before summarising the rest
MAX_REPORTED_FRAMES = 3


def stem(index: int) -> str:
    """File stem of frame ``index``: ``000000``, ``000001``, ..."""
    return f"{index:06d}"


def _fixed_reason(key: str):
    if is_placed_key(key):  # a placed group's material: checked against the placement (render.dataset.placed_materials)
        return None
    for fixed, why in FIXED_KEYS.items():
        if key == fixed or key.startswith(fixed + ".") or fixed.startswith(key + "."):
            return why
    return None


@dataclass(frozen=True)
class DatasetPlan:
    """Everything a worker needs to render any frame of the dataset (picklable).

    Attributes
    ----------
    path : pathlib.Path
        The config file, absolute (relative scene paths resolve against it).
    raw : dict
        The frame config: the TOML without its ``[dataset]`` table.
    dataset : DatasetCfg
        The validated ``[dataset]`` table.
    seed : int
        The root seed.
    count : int
        Number of frames.
    name : str
        The dataset's name (``name`` or the config file's stem).
    kernels : tuple of render.engine.kernel.KernelSpec
        The kernel of each camera (one, or one per rig camera) that renders
        every frame: the motion and distortion branches are on when any
        frame needs them, so no frame recompiles.
    cameras : tuple of str
        The rig's camera names, or ``()`` for a single camera.
    varying_objects : tuple of int
        Instance ids of the objects that differ from frame 0 in some frame;
        every frame sets them (:meth:`Renderer.set_objects`) on a scene
        loaded as frame 0, so a frame's scene is the same whatever the worker
        rendered before it.
    varying_lights : tuple of int
        Indices of the scene's lights that differ from frame 0 in some frame,
        set in every frame the same way (:meth:`Engine.set_lights`).
    fingerprint : str
        sha256 of the config and the scene file: a folder made from another
        config is refused.
    placement : render.dataset.placed.Pool or None
        The ``[placement]`` (the config's, else its scene file's) checked against frame 0's scene, and the pool
        of asset instances a worker loads with the scene to show it
        (:mod:`render.dataset.placed`); ``None`` without one.
    placed_materials : render.dataset.placed_materials.PlacedMaterials or None
        The ``placement.groups.<name>.material.<field>`` keys of ``vary``,
        drawn per placed object per frame; ``None`` without any.
    """

    path: Path
    raw: dict
    dataset: DatasetCfg
    seed: int
    count: int
    name: str
    kernels: tuple
    cameras: tuple
    varying_objects: tuple
    varying_lights: tuple
    fingerprint: str
    placement: Optional[Pool]
    placed_materials: Optional[PlacedMaterials]

    def values(self, index: int) -> dict:
        """Dotted key -> sampled value of frame ``index`` (a view's pose: its first try, :mod:`render.dataset.views`)."""
        return _values(self.dataset, self.seed, index)

    def frame(self, index: int) -> tuple[dict, LoadedConfig]:
        """The sampled values and the validated config of frame ``index``."""
        values = self.values(index)
        return values, validate_frame(self.path, self.raw, values)

    # what a kind of dataset may do differently (render.sequence.plan.SequencePlan): the worker asks these
    def metadata(self, index: int, values: dict) -> dict:
        """What frame ``index`` adds to its JSON: ``{"dataset": {"name", "frames", "sampled"}}``."""
        return {"dataset": {"name": self.name, "frames": self.count, "sampled": values}}

    def render(self, pipeline, loaded: LoadedConfig, index: int, camera_index: int, extra: dict):
        """Render frame ``index`` (one camera of it) with a loaded :class:`render.frame.FramePipeline`."""
        return pipeline.frame(loaded, index, extra_metadata=extra, camera_index=camera_index)

    def write_extra(self, frame, root: Path, stem: str) -> dict:
        """Write files of the frame beyond those of ``render image`` and the depth PNG; kind -> path."""
        return {}


def _values(ds: DatasetCfg, seed: int, index: int) -> dict:
    return {**sampling.frame_values(ds, seed, index), **views.first_pose(ds, seed, index)}


def _split(path, line):
    """``(key, message)`` of a ``path: key: message`` line, or ``None`` (a scene file's line)."""
    prefix = f"{path}: "
    if line.startswith(prefix) and ": " in line[len(prefix):]:
        return tuple(line[len(prefix):].split(": ", 1))
    return None


def _frame_lines(path, index: int, values: dict, lines) -> list[str]:
    """Put the frame into each line and, for a key that was not sampled, the related sampled values."""
    out = []
    for line in lines:
        parts = _split(path, line)
        if parts is None:  # a scene file's line names its own file and key
            out.append(f"{line} (dataset frame {index})")
            continue
        key, message = parts
        sampled = key in values or any(k.startswith(key + ".") or key.startswith(k + ".") for k in values)
        related = {k: v for k, v in values.items() if k.split(".")[0] == key.split(".")[0]}
        note = "" if sampled or not related else " (" + ", ".join(f"{k} = {v!r}" for k, v in related.items()) + ")"
        out.append(f"{path}: {key}: frame {index}{note}: {message}")
    return out


def report_frames(path, count: int, bad: list) -> list[str]:
    """The lines of the invalid frames: a problem every frame has is the config's, said once.

    ``bad`` holds ``(index, values, lines)`` of each invalid frame, in frame
    order: its sampled values and its problem lines (``path: key: message``).
    """
    everywhere = set.intersection(*(set(lines) for _, _, lines in bad)) if len(bad) == count else set()
    out = sorted(everywhere, key=lambda line: bad[0][2].index(line))
    shown = 0
    for index, values, lines in bad:
        rest = [line for line in lines if line not in everywhere]
        if rest and shown < MAX_REPORTED_FRAMES:
            out.extend(_frame_lines(path, index, values, rest))
            shown += 1
    hidden = sum(1 for _, _, lines in bad if any(line not in everywhere for line in lines)) - shown
    if hidden > 0:
        out.append(f"{path}: dataset: {hidden + shown} of {count} frames are invalid (the first {shown} are listed)")
    return out


def fingerprint(raw: dict, scene_file: Path) -> str:
    """sha256 of the config's content and the scene file's bytes."""
    scene = sha256_of(scene_file) if scene_file.is_file() else None
    text = json.dumps({"config": raw, "scene_sha256": scene}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def validate_with_table(path: Path, raw: dict, model: type, table: str) -> tuple:
    """``raw`` as a :class:`~render.config.Config` and ``raw[table]`` as ``model``, checked together.

    Returns ``(config, table)``; raises one :class:`ConfigError` with the
    problems of both (a problem the two report alike, once).
    """
    lines, cfg, sub = [], None, None
    try:
        cfg = Config.model_validate(raw)
    except ValidationError as e:
        lines = validation_lines(path, e)
    try:
        sub = model.model_validate(raw[table])
    except ValidationError as e:
        lines += [line for line in validation_lines(path, e, prefix=table) if line not in lines]
    if lines:
        raise ConfigError(lines)
    return cfg, sub


def plan_dataset(path: str | Path) -> DatasetPlan:
    """Read and validate a dataset config and every one of its frames.

    Raises
    ------
    ConfigError
        One ``file: key: message`` line per problem; a frame's problem also
        names the frame (``file: key: frame 12: message``).
    """
    path = Path(path)
    raw = read_toml(path)
    if "dataset" not in raw:
        raise ConfigError(f"{path}: dataset: required by 'render dataset' (a [dataset] table with frames, vary or sweep)")
    cfg, ds = validate_with_table(path, raw, DatasetCfg, "dataset")
    lines = []
    for table in ("vary", "sweep"):
        for key in getattr(ds, table):
            why = _fixed_reason(key)
            if why:
                lines.append(f"{path}: dataset.{table}.{key_part(key)}: cannot vary: {why}")
    lines += [f"{path}: dataset.vary.{key_part(key)}.{message}" for key, message in sampling.expand_files(ds, path.parent)]
    if lines:
        raise ConfigError(lines)

    base = {k: v for k, v in raw.items() if k != "dataset"}
    count = sampling.frame_count(ds)
    first_scene, bad_frames, kernels, varying, varying_lights = None, [], None, set(), set()
    for index in range(count):
        values = _values(ds, cfg.seed, index)
        try:
            loaded = validate_frame(path, base, values)
            if index == 0:
                first = loaded
            if loaded.scene is not None:
                broken = scene_problems(loaded.scene, loaded.cfg.scene.objects, path)  # cached: each file is read once
                if broken:
                    bad_frames.append((index, values, broken))
                    continue
                if first_scene is None:
                    first_scene = loaded.scene
                else:
                    varying.update(object_changes(first_scene, loaded.scene))
                    varying_lights.update(light_changes(first_scene, loaded.scene))
        except ConfigError as e:
            bad_frames.append((index, values, e.lines))
            continue
        except KeyedError as e:
            bad_frames.append((index, values, [f"{path}: {e.key}: {e.message}"]))
            continue
        specs = [KernelSpec.of(c.loaded) for c in loaded.rig] if loaded.rig else [KernelSpec.of(loaded)]
        try:
            kernels = specs if kernels is None else [k.covering(s) for k, s in zip(kernels, specs)]
        except ValueError as e:  # a value the kernel compiles, changed by a key that is not fixed
            raise ConfigError(f"{path}: dataset: frame {index}: {e}")
    if bad_frames:
        raise ConfigError(report_frames(path, count, bad_frames))
    pool = pool_of(first)  # the config's placement or its scene file's, against frame 0's scene: the support's pose must not vary
    materials = check_placed_materials(path, ds, pool, len(first_scene.objects) if first_scene is not None else 0)
    support = pool.plan.support_name if pool else None
    if support is not None and first_scene.instance_id(support) in varying:
        raise ConfigError(f"{pool.plan.where('support')}: {support!r} changes between frames (dataset.vary): "
                          "the objects are placed on it as frame 0 has it")
    view = views.view_of(ds)
    if view is not None:
        view_key = f"{path}: dataset.vary.\"{views.VIEW_KEY}\""
        if loaded.rig or loaded.scene is None:
            raise ConfigError(f"{view_key}: a view of an object needs one camera and a scene in our TOML format")
        if not views.matching(view, [o.name for o in first_scene.objects] + (pool.names() if pool else [])):
            raise ConfigError(f"{view_key}.object: {view.object!r} matches no object of the scene")

    abs_path = path.resolve()
    return DatasetPlan(path=abs_path, raw=base, dataset=ds, seed=cfg.seed, count=count, name=cfg.name or path.stem,
                       kernels=tuple(kernels), cameras=tuple(c.name for c in loaded.rig) if loaded.rig else (),
                       varying_objects=tuple(sorted(varying)), varying_lights=tuple(sorted(varying_lights)),
                       fingerprint=fingerprint(raw, Path(loaded.cfg.scene.file)), placement=pool,
                       placed_materials=materials)
