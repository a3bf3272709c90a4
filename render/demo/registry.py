"""The demonstrations ``render demo`` knows: name -> module, in lecture order."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import InputError

#: demo name -> module of render.demo (imported when asked for)
DEMOS = {
    "fov": "fov",
    "dolly_zoom": "dolly_zoom",
    "orthographic": "orthographic",
    "distortion": "distortion",
    "vignetting": "vignetting",
    "dof": "dof",
    "vanishing_points": "vanishing_points",
    "aliasing": "aliasing",
    "rolling_shutter": "rolling_shutter",
    "bayer": "bayer",
    "noise": "noise",
    "aberrations": "aberrations",
    "events": "events",
    "flare": "flare",
}


def demo_module(name: str) -> ModuleType:
    """The module of demonstration ``name``.

    Raises
    ------
    InputError
        For a name that is not a demonstration (exit status 2).
    """
    if name not in DEMOS:
        raise InputError(f"render demo: unknown demonstration {name!r}; one of: {', '.join(DEMOS)} (render demo --list)")
    return importlib.import_module(f"{__package__}.{DEMOS[name]}")


def list_lines() -> list[str]:
    """``render demo --list``: one line per demonstration, its name and its concept."""
    width = max(len(n) for n in DEMOS) + 2
    return [f"{name:<{width}}{demo_module(name).CONCEPT}" for name in DEMOS]
