"""Views that see an object: camera poses tried until the target's rendered masks show enough of it.

``camera.look_at = { object = "...", min_visible_fraction = ..., distance_m = [lo, hi], ... }``
in ``[dataset.vary]`` (:class:`~render.dataset.spec.ObjectView`). Every try
of frame ``i`` comes from that frame's generator for the key
``camera.look_at`` (:meth:`render.seeds.FrameSeeds.vary_rng`): first the
target (one matching object, or all), then ``tries`` camera offsets on the
shell, all drawn before any is tested, so the poses do not depend on the
worker or on what it rendered before. A try is tested on the renderer
itself, with the frame's objects and lights in place: the target's
bounding-box centre (as the loaded scene holds it) is the point looked at,
and its visible and amodal pixels are counted by exact chief-ray casts at
the frame's own resolution (:meth:`render.engine.core.Engine.visible_pixels`).
The first try that meets the constraint is the frame's pose.

Planning (which cannot render) validates each frame with its first try
placed about the world origin: the keys and the target's name are checked
then; the pose itself is settled when the frame renders.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass

import numpy as np

from ..errors import KeyedError
from ..seeds import FrameSeeds
from .sampling import orbit_position
from .spec import VIEW_KEY, DatasetCfg, ObjectView


class NoViewError(RuntimeError):
    """A frame whose tries all failed to see their target well enough (one ``file: key: message`` line)."""


def view_of(ds: DatasetCfg) -> ObjectView | None:
    """The dataset's view of an object, if it has one."""
    spec = ds.vary.get(VIEW_KEY)
    return spec if isinstance(spec, ObjectView) else None


def matching(view: ObjectView, names: list[str]) -> list[str]:
    """The scene's object names ``view.object`` matches (a name, or a glob: ``*``, ``?``, ``[...]``), in scene order."""
    return [n for n in names if fnmatch.fnmatchcase(n, view.object)]


@dataclass(frozen=True)
class Tries:
    """What frame ``index`` tries: its targets and its camera offsets (m, from the target's centre)."""

    targets: tuple
    offsets: tuple


def tries(view: ObjectView, seed: int, index: int, names: list[str]) -> Tries:
    """The targets and every try's camera offset of frame ``index`` (deterministic in ``(seed, index)``).

    Raises
    ------
    KeyedError
        ``camera.look_at.object`` matches no object of the scene.
    """
    found = matching(view, names)
    if not found:
        raise KeyedError(f"dataset.vary.\"{VIEW_KEY}\".object", f"{view.object!r} matches no object of the scene")
    rng = FrameSeeds(seed, index).vary_rng(VIEW_KEY)
    targets = tuple(found) if view.pick == "all" else (found[int(rng.integers(len(found)))],)
    orbit = view.orbit
    return Tries(targets, tuple(tuple(orbit_position(orbit, rng)) for _ in range(view.tries)))


def pose_values(centre, offset) -> dict:
    """``camera.position`` and ``camera.look_at`` of a try (plain floats)."""
    centre = np.asarray(centre, float)
    return {"camera.position": [float(v) for v in centre + np.asarray(offset, float)], "camera.look_at": [float(v) for v in centre]}


def first_pose(ds: DatasetCfg, seed: int, index: int) -> dict:
    """The pose planning validates a frame with: its first try about the world origin (before the scene is known)."""
    view = view_of(ds)
    if view is None:
        return {}
    rng = FrameSeeds(seed, index).vary_rng(VIEW_KEY)
    return pose_values([0.0, 0.0, 0.0], orbit_position(view.orbit, rng))


@dataclass(frozen=True)
class ViewResult:
    """The pose a frame renders with and how well it sees its targets."""

    values: dict
    loaded: object
    info: dict


def choose(plan, index: int, values: dict, engine) -> ViewResult:
    """Try frame ``index``'s poses on ``engine`` until one sees its targets well enough.

    Parameters
    ----------
    plan : render.dataset.plan.DatasetPlan
    index : int
    values : dict
        The frame's sampled values (the view's first-try pose among them: replaced).
    engine : render.engine.core.Engine
        Loaded with the frame's objects and lights already set.

    Returns
    -------
    ViewResult
        ``values`` with the chosen ``camera.position`` and ``camera.look_at``,
        the frame's config validated with them, and ``info`` for the frame's
        JSON: ``targets``, ``visible_fraction`` (per target), ``visible_px``,
        ``try`` (0-based) and ``tries``.

    Raises
    ------
    NoViewError
        No try met the constraint (with ``on_failure = "refuse"``).
    """
    from ..config import validate_frame

    view = view_of(plan.dataset)
    names = list(engine.object_names)
    plan_tries = tries(view, plan.seed, index, names)
    ids = [names.index(n) + 1 for n in plan_tries.targets]
    bounds = [engine.object_bounds(i) for i in ids]
    centre = 0.5 * (np.min([lo for lo, _ in bounds], axis=0) + np.max([hi for _, hi in bounds], axis=0))
    best = None
    for k, offset in enumerate(plan_tries.offsets):
        trial = {**values, **pose_values(centre, offset)}
        loaded = validate_frame(plan.path, plan.raw, trial)
        engine.set_camera(loaded.camera, loaded.exposure_s, loaded.line_time_s)
        counts = engine.visible_pixels(ids)
        fractions = [v / a if a else 0.0 for v, a in (counts[i] for i in ids)]
        pixels = [counts[i][0] for i in ids]
        ok = min(fractions) >= view.min_visible_fraction and min(pixels) >= view.min_pixels
        score = (ok, min(fractions), min(pixels))
        if best is None or score > best[0]:
            best = (score, trial, loaded, k, fractions, pixels)
        if ok:
            break
    (ok, worst, _), trial, loaded, k, fractions, pixels = best
    if not ok and view.on_failure == "refuse":
        raise NoViewError(f"{plan.path}: dataset.vary.\"{VIEW_KEY}\": frame {index}: no view of {', '.join(plan_tries.targets)} in {view.tries} tries has min_visible_fraction "
                          f"{view.min_visible_fraction} and min_pixels {view.min_pixels} (best: try {k}, fraction {worst:.3f}, "
                          f"{min(pixels)} visible pixels): the frame is refused (on_failure = \"best\" renders its best try)")
    info = {"targets": list(plan_tries.targets), "visible_fraction": [round(f, 6) for f in fractions], "visible_px": pixels,
            "try": k, "tries": view.tries, "met": bool(ok)}
    return ViewResult(trial, loaded, info)
