"""A physically based camera simulator on Mitsuba 3.

The Python API (``docs/python.md``)::

    import render

    config = render.load_config("configs/cornell_box.toml", {"render.spp": 16})
    frame = render.render_frame(config)      # arrays and metadata
    render.write_frame(frame, "outputs/cornell_box")

Stages, one sub-package each, bottom up: :mod:`render.validation` and
:mod:`render.errors` (the vocabulary of configs), :mod:`render.io` (files),
:mod:`render.camera` (projection math, numpy), :mod:`render.sensor` (radiance
to raw DN), :mod:`render.isp` (raw to sRGB), :mod:`render.scene` (engine-free
scene description), :mod:`render.engine` (the only importer of
mitsuba/drjit), :mod:`render.config` and :mod:`render.frame` (one frame),
:mod:`render.dof` and :mod:`render.dataset` (many frames),
:mod:`render.api` and :mod:`render.cli`.
"""

from .version import __version__

__all__ = ["load_config", "render_frame", "write_frame", "render_rig", "write_rig", "Frame", "LoadedConfig",
           "InputError", "ConfigError", "SceneError", "EngineError", "__version__"]

_API = {"load_config", "render_frame", "write_frame", "render_rig", "write_rig", "Frame", "LoadedConfig"}
_ERRORS = {"InputError", "ConfigError", "SceneError", "EngineError"}


def __getattr__(name):
    # imported on first use: `import render.errors` (or the CLI's --help) need not load pydantic and numpy
    if name in _API:
        from . import api

        return getattr(api, name)
    if name in _ERRORS:
        from . import errors

        return getattr(errors, name)
    raise AttributeError(f"module 'render' has no attribute {name!r}")
