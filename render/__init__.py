"""A physically based camera simulator on Mitsuba 3.

Stages, one sub-package each: :mod:`render.camera` (projection math, numpy),
:mod:`render.scene` (engine-free scene description), :mod:`render.engine`
(the only importer of mitsuba/drjit), :mod:`render.sensor` (radiance to raw
DN), :mod:`render.isp` (raw to sRGB), :mod:`render.io` (files) and
:mod:`render.dataset` (many frames).
"""

__version__ = "0.1.0"
