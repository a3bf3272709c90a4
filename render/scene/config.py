"""The ``[scene]`` table of a config: the scene file and per-object, per-light overrides."""

from __future__ import annotations

from typing import Any, Optional

from ..validation import FileName, Strict


class SceneCfg(Strict):
    file: FileName
    #: per-object overrides, ``[scene.objects.<name>]``: any field of the named
    #: object in the scene file (position, rotation_deg, scale, material, ...).
    objects: dict[str, dict[str, Any]] = {}
    #: per-light overrides, ``[scene.lights.<name>]``: any field of the named light
    #: (position, intensity, temperature_k, file, rotation_deg, scale, sun_direction, ...).
    lights: dict[str, dict[str, Any]] = {}
    #: ``[scene.environment]``: fields of the scene's one ``envmap`` or ``sunsky`` light, whatever its name.
    environment: dict[str, Any] = {}
    #: the names of the point, spot, directional and constant lights that shine; the others of those types are
    #: off (``on = false``). Default: each light as its scene file says.
    lights_on: Optional[list[str]] = None
