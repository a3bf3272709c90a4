"""Moving objects: pose every object that moves at a given time.

Mitsuba 3.9.1 has no animated transforms, so a frame with moving objects is
rendered in time slices (:mod:`render.engine.slices`), and before
each slice the objects are moved through ``mi.traverse``, which changes data
and never the compiled kernel (DESIGN.md). Shapes with a ``to_world``
parameter (sphere, rectangle, disk, cylinder, chessboard) get the object's
transform at that time; meshes (``box`` is Mitsuba's ``cube`` mesh, ``.obj``
and ``.ply`` files) hold world-space ``vertex_positions``.

An object moves by its ``velocity_mps`` and ``angular_velocity_dps``
(:meth:`render.scene.description.Object.to_world`: a translation, and a turn
about the world axis through its ``position``; a mesh that only translates
has its vertices shifted by ``velocity * time``, one that spins gets its
load-time vertices and normals moved by ``Object.motion(time)``) unless it
has been given a pose function (:meth:`MovingObjects.set_poses`, a
sequence's trajectory): then it gets ``pose(time)``, rotation included, and
a mesh's vertices (and normals) are its load-time ones moved by
``pose(time) M_load^-1``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import drjit as dr
import mitsuba as mi
import numpy as np

from ..errors import EngineError
from .asset_builder import world_part_instance
from .scene_builder import _local_scale, object_to_world, shape_key  # the unit shape's scale, as object_to_world applies it

#: a pose function: seconds since the frame start -> 4x4 local -> world matrix
#: (the object's own frame, as ``Object.to_world``: before the shape's unit scale);
#: it may have a ``max_angular_speed_radps`` attribute (rad/s), an upper bound of its
#: angular speed, so that image speeds are sampled finely enough for a fast turn
PoseFunction = Callable[[float], np.ndarray]


class MovingObjects:
    """The objects of a loaded scene that move, and the time they are posed at.

    Parameters
    ----------
    scene : mi.Scene
        Loaded from :func:`render.engine.scene_builder.build_dict` (shape ids
        ``obj<N>``), every object at its pose at time 0.
    objects : sequence of render.scene.description.Object
        All objects of the scene description, in instance-id order.
    ids : iterable of int, optional
        Instance ids of the objects that may move (a kernel's
        ``KernelSpec.moving``); default: those that move (a velocity or an
        angular velocity, ``Object.moves``).
    """

    def __init__(self, scene, objects, ids=None):
        self.params = mi.traverse(scene)
        shapes = {s.id(): s for s in scene.shapes()}
        ids = {i for i, o in enumerate(objects, start=1) if o.moves} if ids is None else set(ids)
        self._items = []  # (instance id, object, parameter key, vertices at load or None, normals at load or None)
        self.bbox_corners = []  # (corners (8, 3) at time 0, velocity (3,)), in the order of _items
        for iid, obj in enumerate(objects, start=1):
            if iid not in ids:
                continue
            key = shape_key(iid)
            # an asset's emissive parts are meshes of their own (not instanced): they move with it
            keys = [key] * (key in shapes) + sorted(k for k in shapes if world_part_instance(k) == iid)
            if not keys:
                raise EngineError(f"object {obj.name!r}: no Mitsuba shape of that id, so it cannot move")
            for k in keys:
                if f"{k}.to_world" in self.params:
                    self._items.append((iid, obj, f"{k}.to_world", None, None))
                elif f"{k}.vertex_positions" in self.params:
                    base = np.asarray(self.params[f"{k}.vertex_positions"], np.float64).reshape(-1, 3)
                    nkey = f"{k}.vertex_normals"
                    normals = np.asarray(self.params[nkey], np.float64).reshape(-1, 3) if nkey in self.params and dr.width(self.params[nkey]) else None
                    self._items.append((iid, obj, f"{k}.vertex_positions", base, normals))
                else:
                    raise EngineError(f"object {obj.name!r}: its Mitsuba shape exposes neither to_world nor vertex_positions, so it cannot move")
                box = shapes[k].bbox()
                lo, hi = np.array(box.min, float), np.array(box.max, float)
                corners = np.array([[(lo, hi)[c][i] for i, c in enumerate(bits)] for bits in itertools.product((0, 1), repeat=3)])
                self.bbox_corners.append((corners, np.asarray(obj.velocity_mps, float)))
        keys = [key for _, _, key, _, _ in self._items]
        # a mesh's normals key is kept even when it has none: updating its positions looks it up
        keys += [k for _, _, key, _, _ in self._items if (k := key.replace("vertex_positions", "vertex_normals")) != key and k in self.params]
        self.params.keep(keys)
        self._poses = {}
        self.time_s = 0.0

    def __bool__(self) -> bool:
        return bool(self._items)

    @property
    def ids(self) -> tuple[int, ...]:
        """Instance ids of the objects that move (each once)."""
        return tuple(dict.fromkeys(iid for iid, *_ in self._items))

    def set_poses(self, poses: dict[int, PoseFunction] | None) -> None:
        """Give objects pose functions (instance id -> ``pose(time_s)``); ``None``: every object by its velocity.

        Objects not in ``poses`` move by their velocity. The next
        :meth:`set_time` poses every object anew.
        """
        unknown = sorted(set(poses or {}) - set(self.ids))
        if unknown:
            raise ValueError(f"objects {unknown} were not loaded as moving objects (KernelSpec.moving)")
        self._poses = dict(poses or {})
        self.time_s = None

    def _relative(self, iid, obj, time_s):
        """The rigid map (4x4) from the object's load-time pose to its pose at ``time_s``.

        ``pose(time) M_load^-1`` with a pose function, else ``Object.motion(time)``
        (its velocity and angular velocity).
        """
        if iid in self._poses:
            return self._poses[iid](time_s) @ np.linalg.inv(obj.to_world())
        return obj.motion(time_s)

    def _translates(self, iid, obj) -> bool:
        """Whether the object only translates, by its velocity (no pose function, no angular velocity)."""
        return iid not in self._poses and not any(obj.angular_velocity_dps)

    def max_turn_rad(self, duration_s: float) -> float:
        """The largest angle (radians) an object turns in ``duration_s`` (0 when none turns).

        From its angular velocity, or for a pose function from its
        ``max_angular_speed_radps`` (0 when it has none).
        """
        def rate(iid, obj):
            if iid in self._poses:
                return float(getattr(self._poses[iid], "max_angular_speed_radps", 0.0))
            return float(np.linalg.norm(np.radians(obj.angular_velocity_dps)))

        return max((rate(iid, obj) * duration_s for iid, obj, *_ in self._items), default=0.0)

    def tracks(self, times_s) -> list[np.ndarray]:
        """World positions of each moving object's bounding-box corners at ``times_s``: one (T, 8, 3) array per object.

        The corners move rigidly with the object, so a turn is followed too
        (the box holds the object at every instant, and the fastest point of
        a rigid motion within it is one of its corners: speed is convex in the point).
        """
        t = np.asarray(times_s, float)
        out = []
        for (iid, obj, *_), (corners, v) in zip(self._items, self.bbox_corners):
            if self._translates(iid, obj):
                out.append(corners[None, :, :] + t[:, None, None] * v)
            else:
                m = np.stack([self._relative(iid, obj, float(s)) for s in t])  # (T, 4, 4)
                out.append(corners[None] @ np.transpose(m[:, :3, :3], (0, 2, 1)) + m[:, None, :3, 3])
        return out

    def set_time(self, time_s: float) -> None:
        """Move every moving object to its pose at ``time_s`` (seconds since the frame start)."""
        if not self._items or time_s == self.time_s:
            return
        for iid, obj, key, base, normals in self._items:
            posed = iid in self._poses
            if base is None:
                matrix = self._poses[iid](time_s) @ np.diag(np.r_[_local_scale(obj), 1.0]) if posed else object_to_world(obj, time_s)
                self.params[key] = mi.AffineTransform4f(matrix)
            elif self._translates(iid, obj):
                shifted = base + time_s * np.asarray(obj.velocity_mps, float)
                # from float64: Dr.Jit copies and converts it into its own (aligned) memory,
                # where a float32 numpy array would be used in place, and its alignment can
                # give another kernel
                self.params[key] = mi.Float(shifted.ravel())
            else:
                relative = self._relative(iid, obj, time_s)
                linear, shift = relative[:3, :3], relative[:3, 3]
                self.params[key] = mi.Float((base @ linear.T + shift).ravel())
                if normals is not None:
                    n = normals @ np.linalg.inv(linear)  # (L^-T n) for row vectors
                    n /= np.linalg.norm(n, axis=1, keepdims=True)
                    self.params[key.replace("vertex_positions", "vertex_normals")] = mi.Float(n.ravel())
        self.params.update()
        self.time_s = time_s
