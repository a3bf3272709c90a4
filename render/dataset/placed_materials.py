"""``dataset.vary`` keys of a ``[placement]``'s materials: ``"placement.groups.<name>.material.<field>"``.

Each key is drawn once per placed object per frame (object ``<name>/<k>``,
distractors included) from :meth:`render.seeds.FrameSeeds.vary_rng` of
``"<key>[<group>/<k>]"``: a frame's draws depend on the seed, the frame
and the object's name only, not on the worker or the frame order. The
fields and the distributions they take (:data:`FIELDS`):

``base_color``
    ``hsv``, ``uniform`` (RGB triples) or ``choice`` of RGB triples, each
    channel in [0, 1] (linear RGB).
``base_color.file``
    ``files = "glob"`` or ``choice`` of image files (relative to the
    config's folder): the base colour reads the image on the mesh's texture
    coordinates (sRGB for 8-bit images, as a scene's image texture).
``roughness``, ``metallic``
    ``uniform`` or ``choice`` of numbers in [0, 1].

Every material of the placed object's file takes the drawn values; its
other fields stay the file's (normal, bump, roughness or metallic maps that
are not varied, emission, opacity, ...). A varied field loses the file's
texture for it (``base_color``: the base colour texture and the vertex
colours). The objects of a group whose materials vary are not instanced
(:mod:`render.engine.asset_builder`): the pool's slots of that
group each hold their meshes. A slot the frame does not show is set back
to its load-time values, so a frame's materials never depend on the frames
a worker rendered before.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..seeds import FrameSeeds
from ..validation import key_part
from .sampling import draw
from .spec import PLACED_PREFIX, DatasetCfg, Vary

#: a placed group's material key
KEY = re.compile(r"^placement\.groups\.(?P<group>[^.]+)\.material\.(?P<field>.+)$")
#: field -> the distributions it takes (``files`` arrives as a ``choice``, :func:`render.dataset.sampling.expand_files`)
FIELDS = {"base_color": ("hsv", "uniform", "choice"), "base_color.file": ("files", "choice"),
          "roughness": ("uniform", "choice"), "metallic": ("uniform", "choice")}
#: what a slot has at load time (and when parked): any value the frame replaces
LOAD_VALUES = {"base_color": [0.5, 0.5, 0.5], "roughness": 0.5, "metallic": 0.0}


def is_placed_key(key: str) -> bool:
    """A ``dataset.vary`` key of a placed group's material (drawn per placed object, not set in the frame's config)."""
    return key.startswith(PLACED_PREFIX)


@dataclass(frozen=True)
class PlacedMaterials:
    """The checked material keys of a placement and the pool's slots they set (picklable).

    Attributes
    ----------
    vary : dict
        Group name -> field -> ``(key, Vary)``.
    load : dict
        Load-time instance id of every slot of a varying group -> field ->
        its load-time value (the engine's ``own_materials``).
    """

    vary: dict
    load: dict


def _values_ok(field: str, spec: Vary) -> bool:
    """Whether every value ``spec`` can draw lies in the range of ``field``."""
    def unit(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v <= 1.0

    if spec.kind == "hsv":
        return True  # saturation and value are in [0, 1] (spec.HSV): so is the RGB
    ends = spec.uniform if spec.kind == "uniform" else spec.choice
    if field == "base_color":
        return all(isinstance(v, list) and len(v) == 3 and all(map(unit, v)) for v in ends)
    return all(unit(v) for v in ends)


def _problem(key: str, spec: Vary, groups: dict) -> str | None:
    """What is wrong with one material key (``None``: nothing)."""
    m = KEY.match(key)
    if m is None:
        return "only placement.groups.<name>.material.<field> keys of a placement vary (the table's own distributions are its keys)"
    group, field = m["group"], m["field"]
    if group not in groups:
        return f"no placement group named {group!r} (groups: {', '.join(map(repr, groups))})"
    if field not in FIELDS:
        return f"a placed object's material cannot take {field!r} (it varies {', '.join(FIELDS)})"
    if spec.kind not in FIELDS[field]:
        return f"{field} takes {' or '.join(FIELDS[field])}, not {spec.kind}"
    if field != "base_color.file" and spec.kind == "choice" and any(isinstance(v, str) for v in spec.choice):
        return f"{field} takes numbers, not files (an image is base_color.file)"  # a files glob arrives as a choice
    if field == "base_color.file":
        missing = [f for f in spec.choice if not isinstance(f, str) or not Path(f).is_file()]
        return f"not an image file: {missing[0]!r}" if missing else None
    if not _values_ok(field, spec):
        return f"{field} takes values in [0, 1]" + (" (RGB triples)" if field == "base_color" else "")
    return None


def check(path: Path, ds: DatasetCfg, pool, fixed: int) -> PlacedMaterials | None:
    """The material keys of ``ds.vary`` checked against the placement; ``None`` without any.

    Parameters
    ----------
    path : pathlib.Path
        The config file (relative image files resolve against its folder; error lines name it).
    ds : DatasetCfg
        With ``files`` expanded into choices.
    pool : render.dataset.placed.Pool or None
    fixed : int
        The number of the scene file's objects (slot ``k``'s load-time id is ``fixed + k + 1``).

    Raises
    ------
    ConfigError
        One ``file: dataset.vary.<key>: message`` line per bad key.
    """
    keys = {k: v for k, v in ds.vary.items() if is_placed_key(k)}
    if not keys:
        return None
    if pool is None:
        raise ConfigError([f"{path}: dataset.vary.{key_part(k)}: needs a [placement] table" for k in keys])
    groups = {g.name: g for g in pool.plan.spec.groups}
    lines, vary = [], {}
    for key, spec in keys.items():
        if spec.kind == "choice" and key.endswith(".file"):
            spec = Vary(choice=[f if not isinstance(f, str) or Path(f).is_absolute() else str((path.parent / f).resolve()) for f in spec.choice])
        problem = _problem(key, spec, groups)
        if problem is None:
            m = KEY.match(key)
            fields = vary.setdefault(m["group"], {})
            if {"base_color", "base_color.file"} <= {*fields, m["field"]}:
                problem = "base_color and base_color.file both set the base colour: vary one"
            fields[m["field"]] = (key, spec)
        if problem is not None:
            lines.append(f"{path}: dataset.vary.{key_part(key)}: {problem}")
    if lines:
        raise ConfigError(lines)
    load = {}
    for k, slot in enumerate(pool.slots, start=fixed + 1):
        if slot.group in vary:
            load[k] = {f: (spec.choice[0] if f == "base_color.file" else LOAD_VALUES[f]) for f, (_, spec) in vary[slot.group].items()}
    return PlacedMaterials(vary, load)


def apply(materials: PlacedMaterials, seed: int, index: int, shown: dict, engines) -> dict:
    """Draw frame ``index``'s materials of the shown placed objects and set them (parked slots: their load-time values).

    Parameters
    ----------
    materials : PlacedMaterials
    seed : int
        The config's root seed.
    index : int
        The frame.
    shown : dict of int -> str
        Load-time instance id of each slot the frame shows -> the placed object's name (``<group>/<k>``).
    engines : iterable of render.engine.core.Engine

    Returns
    -------
    dict
        Key -> object name -> drawn value, for the frame's JSON (``dataset.sampled``).
    """
    seeds = FrameSeeds(seed, index)
    values, sampled = {}, {}
    for iid, at_load in materials.load.items():
        name = shown.get(iid)
        if name is None:
            values[iid] = at_load
            continue
        values[iid] = {}
        for field, (key, spec) in materials.vary[name.rsplit("/", 1)[0]].items():
            values[iid][field] = sampled.setdefault(key, {})[name] = draw(spec, seeds.vary_rng(f"{key}[{name}]"))
    for engine in engines:
        engine.set_asset_materials(values)
    return {key: dict(sorted(by_name.items(), key=lambda kv: int(kv[0].rsplit("/", 1)[1]))) for key, by_name in sampled.items()}
