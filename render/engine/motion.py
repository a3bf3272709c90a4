"""Moving objects: pose every object that has a velocity at a given time.

Mitsuba 3.9.1 has no animated transforms, so a frame with moving objects is
rendered in time slices (:mod:`render.sensor.rolling_shutter`), and before
each slice the objects are moved through ``mi.traverse``, which changes data
and never the compiled kernel (DESIGN.md). Shapes with a ``to_world``
parameter (sphere, rectangle, disk, cylinder, chessboard) get the object's
transform at that time; meshes (``box`` is Mitsuba's ``cube`` mesh, ``.obj``
and ``.ply`` files) hold world-space ``vertex_positions``, which are shifted
by ``velocity * time`` (object motion is a pure translation).
"""

from __future__ import annotations

import itertools

import mitsuba as mi
import numpy as np

from ..errors import EngineError
from .scene_builder import object_to_world, shape_key


class MovingObjects:
    """The objects of a loaded scene that move, and the time they are posed at.

    Parameters
    ----------
    scene : mi.Scene
        Loaded from :func:`render.engine.scene_builder.build_dict` (shape ids
        ``obj<N>``), every object at its pose at time 0.
    objects : sequence of render.scene.description.Object
        All objects of the scene description, in instance-id order.
    """

    def __init__(self, scene, objects):
        self.params = mi.traverse(scene)
        shapes = {s.id(): s for s in scene.shapes()}
        self._items = []  # (object, parameter key, vertices at time 0 or None)
        self.bbox_corners = []  # (corners (8, 3) at time 0, velocity (3,))
        for iid, obj in enumerate(objects, start=1):
            if not np.any(obj.velocity_mps):
                continue
            key = shape_key(iid)
            if f"{key}.to_world" in self.params:
                self._items.append((obj, f"{key}.to_world", None))
            elif f"{key}.vertex_positions" in self.params:
                base = np.asarray(self.params[f"{key}.vertex_positions"], np.float64).reshape(-1, 3)
                self._items.append((obj, f"{key}.vertex_positions", base))
            else:
                raise EngineError(f"object {obj.name!r}: its Mitsuba shape exposes neither to_world nor vertex_positions, so it cannot move")
            box = shapes[key].bbox()
            lo, hi = np.array(box.min, float), np.array(box.max, float)
            corners = np.array([[(lo, hi)[c][i] for i, c in enumerate(bits)] for bits in itertools.product((0, 1), repeat=3)])
            self.bbox_corners.append((corners, np.asarray(obj.velocity_mps, float)))
        self.params.keep([key for _, key, _ in self._items])
        self.time_s = 0.0

    def __bool__(self) -> bool:
        return bool(self._items)

    def set_time(self, time_s: float) -> None:
        """Move every moving object to its pose at ``time_s`` (seconds since the frame start)."""
        if not self._items or time_s == self.time_s:
            return
        for obj, key, base in self._items:
            if base is None:
                self.params[key] = mi.AffineTransform4f(object_to_world(obj, time_s))
            else:
                shifted = base + time_s * np.asarray(obj.velocity_mps, float)
                # from float64: Dr.Jit copies and converts it into its own (aligned) memory,
                # where a float32 numpy array would be used in place, and its alignment can
                # give another kernel
                self.params[key] = mi.Float(shifted.ravel())
        self.params.update()
        self.time_s = time_s
