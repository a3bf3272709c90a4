"""The ``[scene]`` table of a config: the scene file and per-object overrides."""

from __future__ import annotations

from typing import Any

from ..validation import FileName, Strict


class SceneCfg(Strict):
    file: FileName
    #: per-object overrides, ``[scene.objects.<name>]``: any field of the named
    #: object in the scene file (position, rotation_deg, scale, material, ...).
    objects: dict[str, dict[str, Any]] = {}
