"""The ``[dof]`` table of ``render dof``: the sweep, the targets, the circle of confusion, the focus pull.

Checks against the camera and the scene are :func:`render.dof.plan.config_problems`.
"""

from __future__ import annotations

from typing import Annotated, Optional

from pydantic import Field

from ..validation import Distinct, PositiveFloat, Strict

SweepList = Annotated[list[PositiveFloat], Field(min_length=1, max_length=16), Distinct]


class DofCfg(Strict):
    """``[dof]``: the depth-of-field sweep of ``render dof`` (see render.dof)."""

    f_numbers: SweepList
    focus_distances_m: SweepList
    #: names of emissive disks of the scene facing the camera; default: every emissive disk
    targets: Optional[Annotated[list[str], Field(min_length=1), Distinct]] = None
    #: circle of confusion for the near/far limits and the hyperfocal distance:
    #: on the sensor in mm, or in pixels (default: 1 px)
    coc_mm: Optional[PositiveFloat] = None
    coc_px: Optional[PositiveFloat] = None
    #: focus pull: frames rendered (shown forth and back), spp, f-number (default:
    #: the smallest of f_numbers), focus range (default: nearest to farthest target)
    gif_frames: Annotated[int, Field(ge=2, le=120)] = 24
    gif_spp: Annotated[int, Field(ge=1, le=1 << 16)] = 64
    gif_f_number: Optional[PositiveFloat] = None
    gif_focus_range_m: Optional[Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]] = None
    gif_frame_ms: Annotated[int, Field(ge=20, le=10_000)] = 100
