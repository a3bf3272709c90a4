"""Per-frame values of a dataset: draws from ``vary`` and grid points of ``sweep``.

Every draw of frame ``i`` for key ``k`` comes from
:meth:`render.seeds.FrameSeeds.vary_rng` (``SeedSequence([seed, i])``, child
2, grandchild ``crc32(k)``), so a frame's values do not depend on the other
frames, on which worker draws them or on the order of the keys.
"""

from __future__ import annotations

import colorsys
import copy
import math
from typing import Any

import numpy as np

from ..seeds import FrameSeeds
from .spec import HSV, PLACED_PREFIX, DatasetCfg, ObjectView, Orbit, SphereCap, Vary, span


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


def cap_point(cap: SphereCap, rng: np.random.Generator) -> list[float]:
    """A point on the cap: uniform in area (cos of the polar angle uniform), distance uniform in ``radius_m``.

    The azimuth is measured in the plane normal to ``axis`` from the
    direction of the world axis least aligned with ``axis`` (x, then z).
    """
    r0, r1 = span(cap.radius_m)
    radius = rng.uniform(r0, r1)
    cos_polar = rng.uniform(math.cos(math.radians(cap.polar_max_deg)), 1.0)
    azimuth = rng.uniform(0.0, 2.0 * math.pi)
    axis = np.asarray(cap.axis, float) / np.linalg.norm(cap.axis)
    ref = np.eye(3)[0] if abs(axis[0]) < 0.9 else np.eye(3)[2]
    u = ref - axis * (ref @ axis)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    sin_polar = math.sqrt(max(0.0, 1.0 - cos_polar * cos_polar))
    direction = cos_polar * axis + sin_polar * (math.cos(azimuth) * u + math.sin(azimuth) * v)
    return _plain(np.asarray(cap.centre, float) + radius * direction)


def hsv_colour(hsv: HSV, rng: np.random.Generator) -> list[float]:
    """An RGB triple whose hue (wrapped at 360 degrees), saturation and value are uniform in their ranges."""
    h, s, v = (rng.uniform(*span(getattr(hsv, name))) for name in ("hue_deg", "saturation", "value"))
    return _plain(colorsys.hsv_to_rgb((h / 360.0) % 1.0, s, v))


def draw(spec: Vary, rng: np.random.Generator) -> Any:
    """One value of a distribution (a float, a list of floats or a choice)."""
    kind = spec.kind
    if kind == "sphere_cap":
        return cap_point(spec.sphere_cap, rng)
    if kind == "hsv":
        return hsv_colour(spec.hsv, rng)
    if kind == "subset":
        lo, hi = spec.subset.counts
        picked = rng.choice(len(spec.subset.of), size=int(rng.integers(lo, hi + 1)), replace=False)
        return [copy.deepcopy(spec.subset.of[i]) for i in sorted(int(i) for i in picked)]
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
    (``rig.look_at`` after ``rig.position``). A view of an object
    (:class:`~render.dataset.spec.ObjectView`) is drawn by
    :mod:`render.dataset.views`, which needs the scene: it is left out here.
    ``files`` distributions must have been expanded into choices
    (:func:`render.dataset.views.expand_files`, done when the dataset is planned).
    A placed group's material (``placement.groups.<name>.material.<field>``)
    is drawn per placed object by :mod:`render.dataset.placed_materials`: left out too.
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
        if isinstance(spec, ObjectView) or key.startswith(PLACED_PREFIX):
            continue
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



def expand_files(ds: DatasetCfg, base) -> list[tuple[str, str]]:
    """Replace every ``files = "glob"`` of ``ds.vary`` by a choice of the files it matches, in place.

    Parameters
    ----------
    ds : DatasetCfg
    base : pathlib.Path
        The config's folder (relative globs are relative to it).

    Returns
    -------
    list of (key, message)
        Globs that match no file.
    """
    import glob
    from pathlib import Path

    problems = []
    for key, spec in ds.vary.items():
        if isinstance(spec, Vary) and spec.files is not None:
            pattern = spec.files if Path(spec.files).is_absolute() else str(Path(base) / spec.files)
            matches = sorted(str(Path(p).resolve()) for p in glob.glob(pattern, recursive=True) if Path(p).is_file())
            if not matches:
                problems.append((key, f"files: {spec.files!r} matches no file"))
                continue
            ds.vary[key] = Vary(choice=matches)
    return problems
