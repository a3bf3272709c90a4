"""The ``[placement]`` table: which assets, how many, where, and by which method.

Keys (DESIGN.md, "Placement and randomisation"; docs/placement.md): the
method (``physics`` drops the assets onto ``support`` with PyBullet,
``scatter`` draws collision-free poses), the start or scatter ``region``
(world frame, metres), the physics time limit and rest thresholds, and
``[[placement.groups]]`` of assets. Checks that need no file are here;
:func:`render.placement.place.load_placement` adds those that read the
scene and the asset files.
"""

from __future__ import annotations

import re
from typing import Annotated, Literal, Optional

from pydantic import Field, model_validator

from ..errors import InputError, KeyedError
from ..validation import Distinct, FileName, PositiveFloat, Strict, Vec3, typed_union

#: the largest number of objects one group may ask for per frame
MAX_COUNT = 1000

class PlacementError(InputError):
    """A frame's placement failed: the region cannot hold its objects, or objects still move (or fell off) at the time limit."""


Count = Annotated[list[Annotated[int, Field(ge=0, le=MAX_COUNT)]], Field(min_length=2, max_length=2)]
ScaleRange = Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]


class Region(Strict):
    """An axis-aligned box in the world frame, metres: ``min`` and ``max`` corners."""

    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self):
        for axis, lo, hi in zip("xyz", self.min, self.max):
            if not lo < hi:
                raise KeyedError("max", f"must exceed min on every axis ({axis}: {hi:g} <= {lo:g})")
        return self


class Decomposition(Strict):
    """CoACD's parameters (its own names and defaults; ``seed`` fixed at 0 for reproducibility).

    ``threshold`` is the concavity each convex part may keep (a fraction of
    the mesh's size, CoACD's 0.01-1); ``max_convex_hulls`` caps the number
    of parts (none: as many as the threshold needs).
    """

    threshold: Annotated[float, Field(ge=0.01, le=1.0)] = 0.05
    max_convex_hulls: Optional[Annotated[int, Field(ge=1, le=1000)]] = None
    resolution: Annotated[int, Field(ge=100, le=100_000)] = 2000
    preprocess_resolution: Annotated[int, Field(ge=10, le=200)] = 50
    mcts_iterations: Annotated[int, Field(ge=10, le=10_000)] = 150
    mcts_nodes: Annotated[int, Field(ge=1, le=100)] = 20
    mcts_max_depth: Annotated[int, Field(ge=1, le=10)] = 3


class Group(Strict):
    """One ``[[placement.groups]]`` entry: assets drawn per frame and how."""

    name: str
    #: a glob (``"assets/*.ply"``) or a list of files, relative to the file that names them
    assets: typed_union({"string": FileName, "array": Annotated[list[FileName], Field(min_length=1), Distinct]},
                        "a glob or a list of files")
    #: [lo, hi] objects per frame, inclusive
    count: Count
    units: Literal["m", "cm", "mm"] = "m"
    #: draw assets with replacement (one file may appear several times in a frame)
    repeat: bool = True
    #: relative draw weights, one per file of an ``assets`` list
    weights: Optional[Annotated[list[PositiveFloat], Field(min_length=1)]] = None
    #: a uniform scale, or [lo, hi]: each object's own scale drawn uniformly
    scale: typed_union({"number": PositiveFloat, "array": ScaleRange}, "a number > 0 or [lo, hi]") = 1.0
    #: false: distractors (id 0 in masks, no labels)
    label: bool = True
    #: scatter only: turn objects about the support's normal (or world +y) only; false: any rotation
    upright: bool = True

    @model_validator(mode="after")
    def _fields(self):
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", self.name):
            raise KeyedError("name", f"must be a plain name (letters, digits, '_', '-'; got {self.name!r}): objects are named '<name>/<k>'")
        lo, hi = self.count
        if lo > hi:
            raise KeyedError("count", f"[lo, hi] needs lo <= hi (got {self.count})")
        if hi == 0:
            raise KeyedError("count", "places no object (hi = 0)")
        if isinstance(self.scale, list) and not self.scale[0] <= self.scale[1]:
            raise KeyedError("scale", f"[lo, hi] needs lo <= hi (got {self.scale})")
        if self.weights is not None:
            if isinstance(self.assets, str):
                raise KeyedError("weights", "needs assets as a list of files (one weight per file), not a glob")
            if len(self.weights) != len(self.assets):
                raise KeyedError("weights", f"one weight per asset file: {len(self.assets)} files, {len(self.weights)} weights")
        return self

    def scale_range(self) -> tuple[float, float]:
        """(lo, hi) of the drawn scale (equal for a fixed scale)."""
        return (self.scale, self.scale) if isinstance(self.scale, float) else tuple(self.scale)


class Placement(Strict):
    """The whole ``[placement]`` table (world frame, metres, seconds; world +y is up, gravity along -y)."""

    method: Literal["physics", "scatter"]
    #: a named scene object: physics drops onto it; scatter stands objects on it (absent: free in the region)
    support: Optional[str] = None
    #: physics: the start poses; scatter: where objects go (on the support: its footprint)
    region: Region
    #: physics: the simulated time limit
    settle_s: Annotated[float, Field(gt=0, le=120)] = 4.0
    #: physics: the rest thresholds. Mean speeds over rest_window_s below 10 times both start a restart check
    #: (render.placement.physics.simulate), which is passed when a fresh world moves nothing farther than both allow in 1 s
    rest_speed_mps: PositiveFloat = 0.001
    rest_angular_speed_dps: PositiveFloat = 1.0
    rest_window_s: Annotated[float, Field(gt=0, le=10)] = 0.1  # physics.REST_WINDOW_S (not imported: the schema loads no PyBullet)
    #: physics: the fixed time step and the constraint solver's iterations per step
    time_step_s: Annotated[float, Field(gt=0, le=0.05)] = 1.0 / 240.0
    solver_iterations: Annotated[int, Field(ge=1, le=1000)] = 50
    #: physics: objects still moving at the time limit, or fallen off the support: refuse the frame,
    #: or render it as it lies (fallen objects left out); the frame's report says which
    unsettled: Literal["refuse", "render"] = "refuse"
    #: start poses (physics) or poses (scatter) tried per object before the region is declared full
    max_tries: Annotated[int, Field(ge=1, le=100_000)] = 200
    decomposition: Decomposition = Decomposition()
    groups: Annotated[list[Group], Field(min_length=1)]

    @model_validator(mode="after")
    def _fields(self):
        if self.method == "physics":
            if self.support is None:
                raise KeyedError("support", "required for method = 'physics' (the object the assets fall onto)")
            for i, g in enumerate(self.groups):
                if "upright" in g.model_fields_set:
                    raise KeyedError(f"groups[{i}].upright", "applies to method = 'scatter' (physics decides how objects lie)")
        else:
            for key in ("settle_s", "rest_speed_mps", "rest_angular_speed_dps", "rest_window_s", "time_step_s",
                        "solver_iterations", "unsettled", "decomposition"):
                if key in self.model_fields_set:
                    raise KeyedError(key, "applies to method = 'physics'")
        if self.method == "physics" and self.rest_window_s >= self.settle_s:
            raise KeyedError("rest_window_s", f"must be shorter than settle_s ({self.rest_window_s:g} >= {self.settle_s:g})")
        seen = set()
        for i, g in enumerate(self.groups):
            if g.name in seen:
                raise KeyedError(f"groups[{i}].name", f"{g.name!r} is used by an earlier group too")
            seen.add(g.name)
        return self
