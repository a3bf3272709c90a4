"""Per-frame values of a dataset: draws from ``vary`` and grid points of ``sweep``.

Every draw of frame ``i`` for key ``k`` comes from
:meth:`render.seeds.FrameSeeds.vary_rng` (``SeedSequence([seed, i])``, child
2, grandchild ``crc32(k)``), so a frame's values do not depend on the other
frames, on which worker draws them or on the order of the keys.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from ..seeds import FrameSeeds
from .spec import DatasetCfg, Orbit, Vary, span


def _plain(x):
    """Numpy scalars and arrays to Python floats and lists (JSON, TOML-like values)."""
    a = np.asarray(x, float)
    return float(a) if a.ndim == 0 else [float(v) for v in a]


def orbit_position(orbit: Orbit, rng: np.random.Generator) -> list[float]:
    """A camera position on the orbit's spherical cap (metres, world frame).

    Azimuth uniform, sin(elevation) uniform (uniform area on the cap),
    distance uniform; pole +y, azimuth 0 towards +z, 90 degrees towards +x.
    """
    r0, r1 = span(orbit.radius)
    a0, a1 = (math.radians(a) for a in span(orbit.azimuth_deg))
    s0, s1 = (math.sin(math.radians(e)) for e in span(orbit.elevation_deg))
    radius = rng.uniform(r0, r1)
    azimuth = rng.uniform(a0, a1)
    sin_el = rng.uniform(s0, s1)
    cos_el = math.sqrt(max(0.0, 1.0 - sin_el * sin_el))
    offset = radius * np.array([cos_el * math.sin(azimuth), sin_el, cos_el * math.cos(azimuth)])
    return _plain(np.asarray(orbit.target, float) + offset)


def draw(spec: Vary, rng: np.random.Generator) -> Any:
    """One value of a distribution (a float, a list of floats or a choice)."""
    kind = spec.kind
    if kind == "choice":
        return copy.deepcopy(spec.choice[int(rng.integers(len(spec.choice)))])
    if kind == "orbit":
        return orbit_position(spec.orbit, rng)
    a, b = (np.asarray(v, float) for v in getattr(spec, kind))
    if kind == "uniform":
        return _plain(rng.uniform(a, b))
    if kind == "log_uniform":
        return _plain(np.exp(rng.uniform(np.log(a), np.log(b))))
    return _plain(rng.normal(a, b))


def grid_size(ds: DatasetCfg) -> int:
    return math.prod(len(v) for v in ds.sweep.values()) if ds.sweep else 1


def frame_count(ds: DatasetCfg) -> int:
    """``frames x grid`` (``frames`` defaults to 1 when there is a sweep)."""
    return (ds.frames or 1) * grid_size(ds)


def frame_values(ds: DatasetCfg, seed: int, index: int) -> dict:
    """Dotted key -> value for frame ``index``: sweep point, then draws.

    An orbit adds ``camera.look_at`` (its target) after ``camera.position``
    (``rig.look_at`` after ``rig.position``).
    """
    values = {}
    if ds.sweep:
        keys = list(ds.sweep)
        sizes = [len(ds.sweep[k]) for k in keys]
        point = index % math.prod(sizes)
        for key, choice in zip(keys, _unravel(point, sizes)):
            values[key] = copy.deepcopy(ds.sweep[key][choice])
    seeds = FrameSeeds(seed, index)
    for key, spec in ds.vary.items():
        values[key] = draw(spec, seeds.vary_rng(key))
        if spec.orbit is not None:
            values[key.rsplit(".", 1)[0] + ".look_at"] = [float(v) for v in spec.orbit.target]
    return values


def _unravel(point: int, sizes: list[int]) -> list[int]:
    """Grid indices of ``point``, the last key changing fastest (``itertools.product`` order)."""
    out = []
    for n in reversed(sizes):
        point, i = divmod(point, n)
        out.append(i)
    return out[::-1]

