"""The ``[isp]`` keys: demosaicing method and white balance."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..validation import PositiveFloat, Strict, typed_union


class IspCfg(Strict):
    demosaic: Literal["bilinear", "malvar2004", "menon2007"] = "malvar2004"
    white_balance: typed_union({"string": Literal["gray_world", "none"], "array": Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]},
                               "'gray_world', 'none' or three gains [r, g, b] > 0") = "gray_world"
