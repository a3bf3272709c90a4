"""A ``[placement]`` in a ``[sequence]``: placed once, and with ``method = "physics"`` the fall itself is the motion.

The placement runs once for the whole sequence, from the config's seed as a
dataset's frame 0 (:func:`render.placement.place.place` of frame 0: the
arrangement ``render image`` shows of the same config without its
``[sequence]``). The drop starts at the sequence's ``t = 0``.

* ``"physics"``: every object's pose is recorded at **every physics step**
  (``placement.time_step_s``, 1/240 s by default) and becomes a
  :class:`~render.sequence.trajectory.Trajectory` through those samples,
  positions linear, rotations slerped. Between two steps that *is* the
  integrator's motion: Bullet's semi-implicit Euler step moves a body's
  centre of mass at the step's new, constant velocity and turns it at a
  constant angular velocity, which linear positions (of the body's own frame:
  rigidly attached, moving the same way to first order in the step's turn)
  and slerp follow. The sequence then poses and blurs the objects, labels
  them and computes their flow as it does keyframed objects. After the
  simulation ends (every object at rest, or the ``settle_s`` limit with
  ``unsettled = "render"``) each object holds its last pose.
* ``"scatter"``: the objects stand still for the whole sequence.

Objects that fall off the support (``unsettled = "render"``) are left out of
the whole sequence, as a dataset frame leaves them out; the frames' JSON
``placement`` block names them under ``fallen``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..placement.config import PlacementError
from .trajectory import Trajectory


@dataclass(frozen=True)
class PlacedObject:
    """One placed object of a sequence.

    Attributes
    ----------
    table : dict
        Its ``[[objects]]`` table (``shape = "asset"``) at the start pose.
    trajectory : Trajectory or None
        Its recorded fall (asset frame, scaled, -> world); ``None``: it stands still.
    label : bool
        False: a distractor (id 0 in masks, no labels).
    """

    table: dict
    trajectory: Trajectory | None
    label: bool

    @property
    def name(self) -> str:
        return self.table["name"]

    @property
    def scale(self) -> tuple:
        return (self.table["scale"],) * 3


def place_once(path: Path, table, scene, seed: int) -> tuple[list[PlacedObject], dict]:
    """Place a sequence's ``[placement]`` and record its fall.

    Parameters
    ----------
    path : pathlib.Path
        The file the table is written in, the config or its scene file
        (relative asset names resolve against its folder; error lines name it).
    table : dict
        The parsed ``[placement]`` table.
    scene : render.scene.description.Scene or None
        The scene file's objects (frame 0's).
    seed : int
        The config's root seed (the placement is its frame 0).

    Returns
    -------
    objects : list of PlacedObject
        Labelled objects first, then distractors, each in placement order.
    report : dict
        The placement's report (:attr:`render.placement.place.Arrangement.report`).

    Raises
    ------
    ConfigError
        A bad table (one ``file: placement.<key>: message`` line), or the
        region cannot hold the objects, or they do not settle (``unsettled = "refuse"``).
    """
    from ..dataset.placed import load_pool
    from ..placement.place import place

    plan = load_pool(path, table, scene).plan  # the dataset's checks: the table, its files, the support, the names
    physics = plan.spec.method == "physics"
    try:
        arrangement = place(plan, seed, 0, record_period_s=plan.spec.time_step_s if physics else None)
    except PlacementError as e:
        raise ConfigError(e.lines)
    out = []
    for o in arrangement.objects:
        track = None
        if physics:
            times = [t for t, _ in arrangement.trajectory]
            poses = [at[o.name] for _, at in arrangement.trajectory]
            track = Trajectory.of(times, [m[:3, 3] for m in poses], [m[:3, :3] for m in poses], "linear")
        out.append(PlacedObject(o.scene_object(), track if track is not None and track.moves else None, o.label))
    return sorted(out, key=lambda p: not p.label), arrangement.report
