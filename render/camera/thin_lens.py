"""Thin-lens optics (DESIGN.md), all lengths in metres.

``f`` focal length, ``N`` f-number, ``A = f / N`` aperture diameter, ``s_o``
focus distance (along the optical axis), ``s_i = f s_o / (s_o - f)`` image
distance. A point at depth ``z`` images to a blur circle of diameter
``c = A s_i |1/z - 1/s_o|`` on the sensor, ``c_px = A fx |1/z - 1/s_o|`` in
pixels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .intrinsics import Array

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def aperture_diameter(f: Array, N: Array) -> Array:
    """``A = f / N`` (metres)."""
    return f / N


def image_distance(f: Array, s_o: Array) -> Array:
    """``s_i = f s_o / (s_o - f)``: lens to sensor when focused at ``s_o``."""
    return f * s_o / (s_o - f)


def blur_circle_px(z: ArrayLike, A: float, fx: float, s_o: float) -> np.ndarray | float:
    """Blur-circle diameter in pixels, ``A fx |1/z - 1/s_o|``.

    Parameters
    ----------
    z : float or ndarray
        Depth (camera z, metres) of the point.
    A : float
        Aperture diameter, metres.
    fx : float
        Horizontal focal length, pixels (``s_i / pitch`` for a focused lens).
    s_o : float
        Focus distance, metres.
    """
    return A * fx * np.abs(1.0 / np.asarray(z, float) - 1.0 / s_o)


def blur_circle_m(z: ArrayLike, f: float, N: float, s_o: float) -> np.ndarray | float:
    """Blur-circle diameter on the sensor, ``A s_i |1/z - 1/s_o|`` (metres)."""
    return aperture_diameter(f, N) * image_distance(f, s_o) * np.abs(1.0 / np.asarray(z, float) - 1.0 / s_o)


def hyperfocal_distance(f: Array, N: Array, coc: Array) -> Array:
    """``H = f^2 / (N c) + f``: the focus distance whose far limit is infinity."""
    return f * f / (N * coc) + f


def dof_limits(f: float, N: float, s_o: float, coc: float) -> tuple[float, float]:
    """Near and far limits of acceptable sharpness (metres).

    ``near = s (H - f) / (H + s - 2 f)``, ``far = s (H - f) / (H - s)`` (``inf``
    when ``s >= H``); these equal the depths where the blur circle
    :func:`blur_circle_m` reaches ``coc``.
    """
    H = hyperfocal_distance(f, N, coc)
    near = s_o * (H - f) / (H + s_o - 2 * f)
    far = s_o * (H - f) / (H - s_o) if s_o < H else float("inf")
    return near, far


def lens_ray(x: Array, y: Array, ax: Array, ay: Array, focus: Array) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """A thin-lens ray through the aperture point ``(ax, ay)`` (metres, lens plane z = 0).

    It passes through the point ``focus * (x, y, 1)`` of the plane in focus
    that the chief ray of the undistorted normalised coordinates ``(x, y)``
    meets, so every ray of a pixel converges there (arithmetic only: numpy or
    Dr.Jit).

    Returns
    -------
    origin, direction : tuple of 3 (array_like or float)
        Camera frame; ``direction`` is not normalised.
    """
    return (ax, ay, 0.0), (x * focus - ax, y * focus - ay, focus)
