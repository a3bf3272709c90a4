"""The ``[outputs]`` keys: which files a frame writes."""

from __future__ import annotations

from ..validation import Strict


class OutputsCfg(Strict):
    exr: bool = True
    png: bool = True
    raw: bool = True
    dng: bool = False
    metadata: bool = True
