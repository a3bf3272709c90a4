"""Helpers the tests share: paths, small files, an engine with a given shutter, EXR reading, the z-test of two sets of renders."""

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


def block_z(a, b, block: int = 4) -> np.ndarray:
    """|z| per block and channel of ``mean(a) - mean(b)``: are two sets of independent renders the same image?

    ``a`` and ``b`` are sequences of renders (H, W, C), each set with its own
    seeds. Over every ``block`` x ``block`` pixels the difference of the two
    means is divided by its standard error from the renders' own sample
    variances, so for the same image each z is about standard normal (the
    tests bound mean z^2 and max |z|). Blocks black in every render carry no
    information and are left out; a block with zero variance but a nonzero
    difference gives z = inf.
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = a.mean(axis=0) - b.mean(axis=0)
    v = a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b)
    H, W, C = d.shape
    shape = (H // block, block, W // block, block, C)
    ds, vs = d.reshape(shape).sum(axis=(1, 3)), v.reshape(shape).sum(axis=(1, 3))
    informative = (vs > 0) | (ds != 0)
    with np.errstate(divide="ignore"):
        return np.abs(ds[informative]) / np.sqrt(vs[informative])


#: the smallest valid frame config (as a dict: error lines name it ``<dict>``)
MINIMAL_CONFIG = {"scene": {"file": str(ROOT / "scenes" / "flat_field.toml")},
                  "camera": {"width": 64, "height": 48, "fx": 60.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0]}}


def config_problems(values: dict, base: dict | None = None) -> list[tuple[str, str]]:
    """``(dotted key, message)`` of every line ``load_config`` refuses ``base`` with ``values`` set; [] if it loads.

    ``values`` maps dotted keys to values (``{"sensor.bit_depth": 17}``), set on a
    copy of ``base`` (default :data:`MINIMAL_CONFIG`) as the CLI's overrides are.
    """
    import copy

    from render.api import DICT_SOURCE, load_config
    from render.errors import ConfigError

    try:
        load_config(copy.deepcopy(base or MINIMAL_CONFIG), values)
    except ConfigError as e:
        out = []
        for line in e.lines:
            assert line.startswith(f"{DICT_SOURCE}: "), line
            key, _, message = line[len(DICT_SOURCE) + 2:].partition(": ")
            out.append((key, message))
        return out
    return []
