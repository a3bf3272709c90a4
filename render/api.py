"""The Python API: load a config, render a frame, write its files.

These three functions are what ``render image`` runs, and what a notebook or
a script needs (``docs/python.md``)::

    import render

    config = render.load_config("configs/cornell_box.toml", {"render.spp": 16})
    frame = render.render_frame(config)
    frame.radiance            # (H, W, 3) float32, linear radiance
    frame.ground_truth["Z"]   # (H, W) float32, planar depth in metres
    render.write_frame(frame, "outputs/cornell_box")
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np
from pydantic import ValidationError

from .config import COMMAND_TABLES, LoadedConfig, validate_frame
from .errors import ConfigError
from .frame import Frame, FramePipeline, write_frame
from .rig import rectified_baseline, rig_json
from .scene.assets import scene_problems
from .validation import read_toml, validation_lines

#: the name error lines give a config passed as a dict
DICT_SOURCE = "<dict>"


def _command_tables(loaded: LoadedConfig) -> list[str]:
    """Validate ``[dof]`` and ``[dataset]`` (when present) into ``loaded``; their problem lines."""
    from .dataset.spec import DatasetCfg
    from .dof.config import DofCfg
    from .dof.plan import config_problems

    path, lines = loaded.path, []
    for key, schema in (("dataset", DatasetCfg), ("dof", DofCfg)):
        table = getattr(loaded.cfg, key)
        if table is None:
            continue
        try:
            setattr(loaded, key, schema.model_validate(table))
        except ValidationError as e:
            lines.extend(validation_lines(path, e, prefix=key))
    if loaded.dof is not None:
        lines.extend(f"{path}: {m}" for m in config_problems(loaded, loaded.dof))
    return lines


def load_config(source: Union[str, Path, dict], overrides: Optional[dict] = None) -> LoadedConfig:
    """Read, validate and derive a config.

    Parameters
    ----------
    source : str, pathlib.Path or dict
        A TOML config file, or an already parsed config (relative file names
        in a dict resolve against the current folder; error lines name it
        ``<dict>``).
    overrides : dict, optional
        Dotted keys to set after parsing, e.g. ``{"render.spp": 16, "seed": 3}``.

    Returns
    -------
    LoadedConfig
        With the camera model, the scene description and, when the config
        has them, the validated ``[dof]`` and ``[dataset]`` tables. A
        ``[sequence]`` config gives its frame 0, with the whole sequence
        under ``sequence`` (:class:`render.sequence.plan.SequencePlan`).

    Raises
    ------
    ConfigError
        With one ``file: key: message`` line per problem.
    """
    if isinstance(source, dict):
        path, raw = Path(DICT_SOURCE), source
    else:
        path = Path(source)
        raw = read_toml(path)
    if "sequence" in raw:  # every frame and keyframe checked; the config is then the sequence's frame 0
        from .sequence.plan import plan_sequence

        try:
            return plan_sequence(path, raw, overrides).frame(0)[1]
        except RecursionError:
            raise ConfigError(f"{path}: nested too deeply")
    try:
        loaded = validate_frame(path, raw, overrides or {})
        lines = _command_tables(loaded) if any(getattr(loaded.cfg, k) is not None for k in COMMAND_TABLES) else []
        if loaded.scene is not None:  # a corrupt mesh or texture: refused now, not at render time
            lines += scene_problems(loaded.scene, loaded.cfg.scene.objects, path)
        if not lines and loaded.placement_table is not None:  # the config's or its scene file's, checked against the scene (render.dataset.placed)
            from .dataset.placed import pool_of

            loaded.placement = pool_of(loaded)
    except RecursionError:  # arrays or inline tables nested deeper than the checks can follow
        raise ConfigError(f"{path}: nested too deeply")
    if lines:
        raise ConfigError(lines)
    return loaded


def render_frame(config: Union[LoadedConfig, str, Path, dict], progress: Optional[Callable[[int, int], None]] = None) -> Frame:
    """Render one frame: radiance, ground truth, sensor and ISP, metadata.

    Parameters
    ----------
    config : LoadedConfig, path or dict
        A loaded config, or anything :func:`load_config` takes.
    progress : callable, optional
        ``progress(done, total)`` after each rendered tile.

    Returns
    -------
    Frame
        The arrays and the metadata; nothing is written (:func:`write_frame`).
    """
    loaded = config if isinstance(config, LoadedConfig) else load_config(config)
    t0 = time.perf_counter()
    pool, extra = loaded.placement, None
    pipeline = FramePipeline(loaded if pool is None else loaded.with_scene(pool.load_scene(loaded.scene)))
    if pool is not None:  # frame 0 of the placement, shown as a dataset shows it (render.dataset.placed)
        from .dataset.placed import arrange

        arranged = arrange(pool, loaded, loaded.cfg.seed, 0, [pipeline.engine])
        loaded, extra = arranged.loaded, {"placement": arranged.report}
    from .prefetch import after_render, prefetch

    prefetch(*after_render(loaded.cfg.outputs, loaded.cfg.sensor is not None))
    frame = pipeline.frame(loaded, 0, progress, extra_metadata=extra)
    frame.timings_s = {"load": pipeline.load_s, **frame.timings_s, "total": time.perf_counter() - t0}
    return frame


def render_rig(config: Union[LoadedConfig, str, Path, dict], progress: Optional[Callable[[int, int], None]] = None,
               frame_index: int = 0) -> dict[str, Frame]:
    """Render every camera of a ``[rig]`` config at the same instant: ``{camera name: Frame}``.

    Camera ``i`` takes the seeds ``SeedSequence([seed, frame, i])`` (the first
    camera the frame's own); each sees the scene as the config poses it. With
    ``outputs.disparity`` (a rectified pinhole pair) each frame's ground truth
    gains ``disparity`` = ``fx B / Z`` (pixels, 0 on the background). With
    a ``[placement]`` every camera sees frame ``frame_index``'s arrangement,
    placed once (as a dataset's frame shows it, :mod:`render.dataset.placed`).
    """
    loaded = config if isinstance(config, LoadedConfig) else load_config(config)
    if loaded.rig is None:
        raise ConfigError(f"{loaded.path}: rig: render_rig needs a [rig] config (use render_frame for one camera)")
    pool, extra = loaded.placement, None
    shown = loaded if pool is None else loaded.with_scene(pool.load_scene(loaded.scene))
    pipelines = [FramePipeline(cam.loaded) for cam in shown.rig]
    if pool is not None:
        from .dataset.placed import arrange

        arranged = arrange(pool, loaded, loaded.cfg.seed, frame_index, [p.engine for p in pipelines])
        loaded, extra = arranged.loaded, {"placement": arranged.report}
    frames = {}
    for i, (cam, pipeline) in enumerate(zip(loaded.rig, pipelines)):
        t0 = time.perf_counter()
        frame = pipeline.frame(cam.loaded, frame_index, progress, extra_metadata=extra, camera_index=i)
        frame.timings_s = {"load": pipeline.load_s, **frame.timings_s, "total": pipeline.load_s + time.perf_counter() - t0}
        frames[cam.name] = frame
    if loaded.cfg.outputs.disparity:
        baseline = rectified_baseline(*loaded.rig)
        for cam in loaded.rig:
            z = frames[cam.name].ground_truth["Z"]
            with np.errstate(divide="ignore"):
                d = np.where(np.isfinite(z), cam.loaded.camera.fx * baseline / z, 0.0)
            frames[cam.name].ground_truth["disparity"] = d.astype(np.float32)
    return frames


def write_rig(frames: dict[str, Frame], loaded: LoadedConfig, folder: Union[str, Path]) -> dict:
    """Write each camera's frame under ``folder/<camera>/`` and ``folder/rig.json`` (last); returns the paths."""
    from .io.metadata import write_json

    folder = Path(folder)
    meta = rig_json(loaded.rig)  # before any file: a failure here leaves nothing half written
    files = {name: write_frame(frame, folder / name) for name, frame in frames.items()}
    files["rig.json"] = folder / "rig.json"
    write_json(files["rig.json"], meta)
    return files


__all__ = ["load_config", "render_frame", "write_frame", "render_rig", "write_rig", "Frame", "LoadedConfig"]
