"""The exit-pupil search's ray test compiled by Dr.Jit: the same rays as numpy's, 2-3 times faster a lens set-up.

A frame whose f-number or focus is new searches its lens's exit-pupil boxes
(:attr:`render.camera.lens.system.LensSystem.pupil_bounds`): some 600 000
rays from sensor points through the 11 surfaces of the double Gauss. numpy
pays about a microsecond a ray in temporaries; the very trace the render
kernel runs (:func:`render.camera.lens.trace.trace`), traced here on
``drjit.llvm.Float64`` arrays, runs every ray through every surface in one
vectorised, multi-threaded kernel. Its numbers are ``dr.opaque``, so a new
stop or sensor distance reuses the compiled kernel. It is float64 with the
same operations in the same order, and checked to give each ray numpy's
answer and each lens numpy's boxes, bit for bit
(``tests/engine/test_pupil_search.py``).
"""

from __future__ import annotations

import drjit as dr
import numpy as np
from drjit.llvm import Float64

from ..camera.arith import Arith
from ..camera.lens.trace import TraceSurface, trace

#: grid lines a side traced at a time (:func:`render.camera.lens.system.ray_test`): a kernel launch costs about what
#: a few thousand rays do, so wider bands than numpy's 2 pay; measured on the double Gauss, 8 was the fastest
BAND = 8

#: Dr.Jit's elementary functions in float64 (the kernel's :data:`render.engine.camera.DRJIT` is the same names)
_DRJIT64 = Arith(sqrt=dr.sqrt, sin=dr.sin, cos=dr.cos, atan2=dr.atan2, minimum=dr.minimum, maximum=dr.maximum, select=dr.select)


def _opaque(value) -> Float64:
    return dr.opaque(Float64, float(value))


def passes(xs, xr, yr, sensor_z_mm: float, rear_z_mm: float, surfaces, indices, refracting) -> np.ndarray:
    """Whether the rays from sensor points towards rear-plane points pass: :func:`~render.camera.lens.system.sensor_rays_pass`, by Dr.Jit.

    Parameters and result as :func:`~render.camera.lens.system.sensor_rays_pass`
    (numpy arrays in, a bool array of the broadcast shape out).
    """
    shape = np.broadcast_shapes(np.shape(xs), np.shape(xr), np.shape(yr))
    if int(np.prod(shape)) == 0:
        return np.zeros(shape, bool)

    def array(a):
        return Float64(np.ascontiguousarray(np.broadcast_to(np.asarray(a, np.float64), shape)).ravel())

    xs, xr, yr = array(xs), array(xr), array(yr)
    n = dr.width(xs)
    # numpy's operations in numpy's order (system.sensor_rays_pass, system._unit): the same float64 roundings
    zero = dr.zeros(Float64, n)
    dz = zero + _opaque(rear_z_mm - sensor_z_mm)
    dx, dy = xr - xs, yr - 0.0
    norm = dr.sqrt(dx * dx + dy * dy + dz * dz)
    start = (xs, zero, zero + _opaque(sensor_z_mm))
    surfs = [TraceSurface(_opaque(s.z_mm), _opaque(s.curvature_per_mm), _opaque(s.conic), tuple(_opaque(a) for a in s.aspheric),
                          _opaque(s.semi_diameter_mm)) for s in surfaces]
    _, d_out, ok = trace(start, (dx / norm, dy / norm, dz / norm), surfs, [_opaque(n) for n in indices], list(refracting), True, xp=_DRJIT64)
    ok = ok & dr.isfinite(d_out[2])
    return np.asarray(ok, dtype=bool).reshape(shape)
