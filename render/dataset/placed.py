"""A ``[placement]`` redone per frame on a scene loaded once: a pool of asset instances, moved and parked.

The placement is the config's ``[placement]``, else its scene file's
(:func:`render.config.placement_of`). A ``[rig]`` loads the pool on every
camera's engine; :func:`arrange` places a frame once and shows it on all
of them, so every camera sees, and labels, the same objects.

The scene a worker loads holds, after the scene file's own objects, a pool
of *slots*: ``shape = "asset"`` objects, as many of each asset file of each
group as one frame can place (1 without ``repeat``, the group's ``count``
``hi`` with it). They share one ``shapegroup`` per file
(:mod:`render.engine.asset_builder`), so a copy costs an instance, not a mesh.
Each frame, :func:`arrange` places the frame's objects
(:func:`render.placement.place.place`, from the frame's seed), puts each on
the next free slot of its file and moves every slot through
:meth:`~render.engine.core.Engine.set_objects` (``to_world`` through
``mi.traverse``: data, no new kernel). A slot without an object this frame
is *parked*: scaled by :data:`PARK_SCALE` at :attr:`Pool.park`, 1 mm under
the support's surface below the region's centre (inside a solid support,
out of every camera's sight) or the region's centre when there is no
support: a speck that never grows the scene's bounds (which an environment
light's sampling depends on).

The frame's scene (:func:`arrange`'s ``loaded.scene``) is the scene file's
objects followed by the frame's labelled placed objects, named as placement
names them (``<group>/<k>``), each with its ``file``: the frame's labels
(JSON ``objects``, BOP, COCO) are made from it. The engine renumbers its
shapes to match (:meth:`~render.engine.core.Engine.set_instances`): parked
slots and distractors (``label = false``) are background, id 0, in every
mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import ConfigError

#: the scale of a parked slot: a 0.3 m asset becomes 0.3 um across, inside its parking place
PARK_SCALE = 1e-6
#: how far under the support's surface a slot is parked (m)
PARK_DEPTH_M = 1e-3


@dataclass(frozen=True)
class Slot:
    """One instance of the pool: which group and file it shows (its object is ``name`` in the load-time scene)."""

    name: str
    group: str
    file: Path
    units: str


@dataclass(frozen=True)
class Pool:
    """A checked placement and the slots that show its objects (picklable: sent to every worker).

    Attributes
    ----------
    plan : render.placement.place.PlacementPlan
    slots : tuple of Slot
        In load order: the load-time instance id of slot ``k`` is the
        number of the scene file's objects plus ``k + 1``.
    park : tuple of float
        Where unused slots wait (m, world).
    """

    plan: object
    slots: tuple
    park: tuple

    def names(self) -> list[str]:
        """Every name a labelled placed object may have (``<group>/<k>``, k below the group's ``hi``)."""
        return [f"{g.name}/{k}" for g in self.plan.spec.groups if g.label for k in range(g.count[1])]

    def parked(self, slot: Slot) -> dict:
        """The ``[[objects]]`` table of ``slot`` parked (:data:`PARK_SCALE` at :attr:`park`)."""
        return {"name": slot.name, "shape": "asset", "file": str(slot.file), "units": slot.units,
                "position": list(self.park), "scale": PARK_SCALE}

    @cached_property
    def parked_objects(self) -> tuple:
        """Each slot's :meth:`parked` table as an ``Object``, in slot order (validated once, not every frame)."""
        from ..scene.description import Object

        return tuple(Object.model_validate(self.parked(s)) for s in self.slots)

    def models_scene(self, scene) -> tuple:
        """``scene`` with one object of every file the placement may place, at its group's scale: BOP's ``models/``.

        Returns
        -------
        scene : render.scene.description.Scene
        unmodelled : set of str
            The added objects of groups whose ``scale`` is a range: a BOP
            model is one shape in the model frame, scale included
            (:mod:`render.labels.geometry`), so their files get none (they
            still number the files' ``obj_id``).
        """
        from ..scene.description import Object

        first, unmodelled = {}, set()
        for s in self.slots:
            first.setdefault((s.group, s.file), s)
        objects = []
        for s in first.values():
            lo, hi = next(g for g in self.plan.spec.groups if g.name == s.group).scale_range()
            objects.append(Object.model_validate({**self.parked(s), "position": [0.0, 0.0, 0.0], "scale": lo}))
            if lo != hi:
                unmodelled.add(s.name)
        return scene.model_copy(update={"objects": [*scene.objects, *objects]}), unmodelled

    def load_scene(self, scene):
        """``scene`` (the scene file's objects) with every slot appended, parked: what a worker loads."""
        return scene.model_copy(update={"objects": [*scene.objects, *self.parked_objects]})


def _park_point(plan) -> tuple:
    """Under the support's surface below the region's centre, or the region's centre without a support."""
    from ..placement.meshes import ray_down

    lo, hi = np.asarray(plan.spec.region.min, float), np.asarray(plan.spec.region.max, float)
    centre = 0.5 * (lo + hi)
    if plan.support is not None:
        top = max(hi[1], float(plan.support.mesh.vertices[:, 1].max())) + 1.0
        # load_placement checked that this vertical meets the support
        centre[1] = ray_down(plan.support.mesh, np.array([centre[0], top, centre[2]]))[0] - PARK_DEPTH_M
    return tuple(float(v) for v in centre)


def load_pool(path: Path, table, scene) -> Pool:
    """Check a ``[placement]`` against the scene it places into; the pool of slots it needs.

    Parameters
    ----------
    path : pathlib.Path
        The file the table is written in, the config or its scene file
        (relative asset names resolve against its folder; error lines name it).
    table : dict
        The parsed ``[placement]`` table.
    scene : render.scene.description.Scene or None
        The scene file's objects (frame 0's); ``None`` for a Mitsuba XML scene.

    Raises
    ------
    ConfigError
        One ``file: placement.<key>: message`` line (nothing is written but
        the convex-decomposition cache).
    """
    from ..placement.place import load_placement

    if not isinstance(table, dict):
        raise ConfigError(f"{path}: placement: must be a table")
    if scene is None:
        raise ConfigError(f"{path}: placement: places assets into a scene in our TOML format, not a Mitsuba XML scene")
    plan = load_placement(table, path, scene)
    taken = {o.name for o in scene.objects}
    slots = []
    for gi, (g, assets) in enumerate(zip(plan.spec.groups, plan.assets)):
        clash = sorted(n for n in taken if n.startswith(f"{g.name}/"))
        if clash:
            raise ConfigError(f"{path}: placement.groups[{gi}].name: the scene has an object named {clash[0]!r} already: "
                              f"the group's objects are named '{g.name}/<k>'")
        copies = g.count[1] if g.repeat else 1
        for fi, a in enumerate(assets):
            slots += [Slot(f"{g.name}/slot{fi}.{j}", g.name, a.file, g.units) for j in range(copies)]
    return Pool(plan, tuple(slots), _park_point(plan))


def pool_of(loaded) -> Pool | None:
    """:func:`load_pool` of the placement a validated config places: its own, else its scene file's (``None``: none).

    A rig's cameras share the scene (the first camera's is the rig's), so
    one pool serves them all: :func:`arrange` shows a frame on every
    camera's engine.
    """
    source = loaded.placement_table
    return None if source is None else load_pool(*source, loaded.scene)


@dataclass
class Arranged:
    """One frame's placement on the pool.

    Attributes
    ----------
    loaded : render.config.LoadedConfig
        The frame's config whose scene holds the scene file's objects and the frame's labelled placed objects.
    report : dict
        The placement's report (:attr:`render.placement.place.Arrangement.report`) for the frame's JSON.
    shown : dict of int -> str
        Load-time instance id of each slot showing a placed object -> its name (distractors too).
    """

    loaded: object
    report: dict
    shown: dict


def arrange(pool: Pool, loaded, seed: int, index: int, engines) -> Arranged:
    """Place frame ``index`` and show it on ``engines`` (loaded with :meth:`Pool.load_scene`).

    Parameters
    ----------
    pool : Pool
    loaded : render.config.LoadedConfig
        The frame's config (its scene: the scene file's objects, set on the engines already).
    seed : int
        The config's root seed.
    index : int
        The frame.
    engines : iterable of render.engine.core.Engine

    Raises
    ------
    render.placement.config.PlacementError
        The frame cannot be placed (a full region, objects still moving).
    """
    from ..placement.place import place
    from ..scene.description import Object

    arrangement = place(pool.plan, seed, index)
    fixed = loaded.scene.objects
    free: dict = {}
    for k, slot in enumerate(pool.slots, start=len(fixed) + 1):
        free.setdefault((slot.group, slot.file), []).append(k)
    shown, placed, shown_names = {}, [], {}
    for o in arrangement.objects:
        load_iid = free[(o.group, o.file)].pop(0)
        obj = Object.model_validate(o.scene_object())
        shown[load_iid], shown_names[load_iid] = obj, o.name
        if o.label:
            placed.append((obj, load_iid))
    slots = {}
    for k, parked in enumerate(pool.parked_objects, start=len(fixed) + 1):
        obj = shown.get(k) or parked
        slots[k] = (obj, obj.material)
    shape_of = {i: i for i in range(1, len(fixed) + 1)}
    shape_of.update({len(fixed) + j: load_iid for j, (_, load_iid) in enumerate(placed, start=1)})
    scene = loaded.scene.model_copy(update={"objects": [*fixed, *(obj for obj, _ in placed)]})
    names = [o.name for o in scene.objects]
    for engine in engines:
        engine.set_objects(slots)
        engine.set_instances(shape_of, names)
    return Arranged(loaded.with_scene(scene), arrangement.report, shown_names)
