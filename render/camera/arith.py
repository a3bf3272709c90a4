"""The elementary functions the shared camera geometry needs beyond ``+ - * /``.

The camera functions (:mod:`~render.camera.projection`,
:mod:`~render.camera.distortion`) are written once and run on numpy arrays
and, traced into the render kernel, on Dr.Jit arrays. Arithmetic operators
work on both; square roots, trigonometry and selections do not share a name,
so the functions that need them take a namespace ``xp`` with these members.
:data:`NUMPY` is the default; :mod:`render.engine.camera` passes Dr.Jit's
(this package never imports Dr.Jit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Arith:
    """Elementary functions of one array library.

    Attributes
    ----------
    sqrt, sin, cos : callable
        Element-wise.
    atan2 : callable
        ``atan2(y, x)``, radians in ``[-pi, pi]``.
    minimum, maximum : callable
        Element-wise of two arrays (or an array and a float).
    select : callable
        ``select(condition, a, b)``: ``a`` where the condition holds, else ``b``.
    """

    sqrt: Callable
    sin: Callable
    cos: Callable
    atan2: Callable
    minimum: Callable
    maximum: Callable
    select: Callable


#: numpy's functions (float64 arrays or Python floats)
NUMPY = Arith(sqrt=np.sqrt, sin=np.sin, cos=np.cos, atan2=np.arctan2, minimum=np.minimum, maximum=np.maximum, select=np.where)
