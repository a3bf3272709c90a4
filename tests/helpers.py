"""Helpers the tests share: paths, small files, an engine with a given shutter, EXR reading."""

from __future__ import annotations

import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def write(path: Path, text: str) -> Path:
    """Write a dedented text file (folders created); returns its path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def engine(loaded, exposure_s=None, line_time_s=None, distorted=False, timed=False):
    """An :class:`render.engine.core.Engine` for ``loaded`` with its camera set.

    ``exposure_s`` and ``line_time_s`` replace the config's shutter (the
    kernel's time switch follows them); ``distorted`` and ``timed`` force the
    kernel's switches on, as a dataset covering other frames would.
    """
    from render.engine.core import Engine
    from render.engine.kernel import KernelSpec, needs_time
    from render.frame import film_weights

    exp = loaded.exposure_s if exposure_s is None else exposure_s
    line = loaded.line_time_s if line_time_s is None else line_time_s
    spec = KernelSpec.of(loaded)
    spec = replace(spec, distorted=spec.distorted or distorted,
                   timed=spec.timed or timed or needs_time(loaded.camera, exp, line, bool(spec.moving)))
    e = Engine(loaded, spec, film_weights(spec))
    e.set_camera(loaded.camera, exp, line)
    return e


def read_exr(path) -> dict:
    """All channels of an EXR as a dict of (H, W) arrays (OpenEXR, not our writer)."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {name: np.array(ch.pixels) for name, ch in f.channels().items()}
