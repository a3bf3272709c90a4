"""Measurements on rendered pixels: edge positions, stripe centres, straight lines.

Plain numpy, no knowledge of the scene: the demos say where to look (a
window around where the model puts a feature) and these functions say where
the feature is in the pixels.

The film of the renderer integrates each pixel over its square (a box
filter), so a straight edge between two flat levels ``A`` and ``B`` gives a
pixel the value ``A + (B - A) c``, with ``c`` the fraction of its square on
the ``B`` side. Summing the normalised values over a window of whole pixels
that starts on the ``A`` side and ends on the ``B`` side therefore gives the
length of the window beyond the edge exactly, whatever the edge's sub-pixel
phase (:func:`edge_position`); a 50 % crossing interpolated between two
pixels would be off by up to 0.086 px.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: how far (pixels) a pixel's square must stay from an edge to count as a plateau
PLATEAU_MARGIN_PX = 0.25


def edge_window(u_edge: float, u_before: float, u_after: float, margin: float = PLATEAU_MARGIN_PX):
    """Pixel columns around an edge at ``u_edge`` between its neighbours, or ``None``.

    Parameters
    ----------
    u_edge : float
        Where the edge is expected (pixels, OpenCV: pixel ``i`` spans ``[i - 0.5, i + 0.5]``).
    u_before, u_after : float
        The neighbouring edges (or the ends of the flat levels), ``u_before < u_edge < u_after``.
    margin : float
        How far every plateau pixel's square stays from any edge (covers the
        error of the expectation).

    Returns
    -------
    tuple or None
        ``(first, last, left, right)``: the window ``first..last`` (inclusive)
        and the plateau pixels ``first..left`` and ``right..last``; ``None``
        when there is not at least one whole pixel of plateau on each side.
    """
    first = math.ceil(u_before + margin + 0.5)
    last = math.floor(u_after - margin - 0.5)
    left = math.floor(u_edge - margin - 0.5)
    right = math.ceil(u_edge + margin + 0.5)
    if not (first <= left < right <= last):
        return None
    return first, last, left, right


def _level(x: np.ndarray, p: np.ndarray):
    """A plateau's level as a function of position: a straight line through its pixels (a constant for one pixel)."""
    if len(x) < 2:
        return lambda at: np.full_like(np.asarray(at, np.float64), p.mean())
    a, b = np.polyfit(x, p, 1)
    return lambda at: a * np.asarray(at, np.float64) + b


def edge_position(profile: ArrayLike, window: tuple) -> float:
    """Sub-pixel position of the one edge inside ``window`` of a 1-D profile.

    Parameters
    ----------
    profile : array_like (N,)
        Linear values along a line of pixels (index = pixel coordinate).
    window : tuple
        From :func:`edge_window`: ``(first, last, left, right)``.

    Returns
    -------
    float
        ``last + 0.5 - sum((p - A) / (B - A))`` over the window (module
        docstring). ``A`` and ``B`` are the levels of the plateaus
        ``first..left`` and ``right..last``, each a straight line through its
        pixels (so that lighting which changes across the window does not
        shift the edge) evaluated at every pixel; NaN when the levels meet.
    """
    p = np.asarray(profile, np.float64)
    first, last, left, right = window
    x = np.arange(first, last + 1, dtype=np.float64)
    A = _level(x[: left - first + 1], p[first:left + 1])(x)
    B = _level(x[right - first:], p[right:last + 1])(x)
    span = B - A
    if not np.all(np.abs(span) > 1e-9 * np.maximum(np.abs(A), np.abs(B))) or np.any(np.sign(span) != np.sign(span[0])):
        return float("nan")
    s = ((p[first:last + 1] - A) / span).sum()
    return float(last + 0.5 - s)


def stripe_centre(profile: ArrayLike, first: int, last: int, inner_first: int, inner_last: int) -> float:
    """Centre (pixels) of a stripe on a smooth background, along a 1-D profile (see Notes for its accuracy).

    Parameters
    ----------
    profile : array_like (N,)
        Linear values along a line of pixels.
    first, last : int
        The window (inclusive): background on both sides of the stripe.
    inner_first, inner_last : int
        The pixels the stripe may touch (inclusive), inside the window with
        at least two background pixels on each side.

    Returns
    -------
    float
        The centroid of ``profile - background`` over ``inner_first..inner_last``,
        the background being a straight line fitted to the other pixels of the
        window (so that light changing across the window does not pull the
        centroid); NaN when the stripe is no brighter or darker than its
        background.

    Notes
    -----
    The centroid of a box-filtered stripe ``w`` pixels wide is off its centre
    by ``(e (1 - e) - d (1 - d)) / 2 w`` pixels, ``d`` and ``e`` the fractions
    of the end pixels the stripe leaves uncovered and covers: at most
    ``1 / 8w``, and 0 on average over the stripe's sub-pixel phase. Along a
    line that slants across the rows the phase turns over every few rows, and
    a straight line fitted through many rows averages it away; an upright
    line keeps one phase, which shifts it sideways without turning it.
    """
    p = np.asarray(profile, np.float64)
    x_bg = np.r_[np.arange(first, inner_first), np.arange(inner_last + 1, last + 1)]
    k, c = np.polyfit(x_bg.astype(np.float64), p[x_bg], 1)
    x = np.arange(inner_first, inner_last + 1, dtype=np.float64)
    w = p[inner_first:inner_last + 1] - (k * x + c)
    total = w.sum()
    if not abs(total) > 0:
        return float("nan")
    return float((w * x).sum() / total)


def fit_line(x: ArrayLike, y: ArrayLike) -> tuple[float, float, float]:
    """Least-squares ``y = a x + b``: ``(a, b, rms residual)``."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    A = np.stack([x, np.ones_like(x)], axis=1)
    (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(a), float(b), float(np.sqrt(np.mean((y - (a * x + b)) ** 2)))


def sagitta(points: ArrayLike, centre: ArrayLike) -> float:
    """Bow of a row of points (pixels): how far its middle stands off the chord through its ends.

    A parabola is fitted (least squares) to every point's distance from the
    straight line through the first and the last point, against its position
    along that line; the sagitta is the parabola's height at the middle of
    the chord above the mean of its heights at the two ends. Using every
    point, it averages the errors of a corner detector; applied to points
    projected by a model it gives the model's bow, so the two compare like
    for like. Signed positive when the row bulges away from ``centre``
    (barrel distortion bows a line outwards), negative when it bends
    towards it (pincushion).
    """
    p = np.asarray(points, np.float64)
    a, b = p[0], p[-1]
    length = float(np.linalg.norm(b - a))
    d = (b - a) / length
    n = np.array([-d[1], d[0]])
    s = (p - a) @ d / length
    h = (p - a) @ n
    c = np.polyfit(s, h, 2)
    bow = float(np.polyval(c, 0.5) - 0.5 * (np.polyval(c, 0.0) + np.polyval(c, 1.0)))
    outward = ((a + b) / 2.0 - np.asarray(centre, np.float64)) @ n
    return bow * (1.0 if outward >= 0 else -1.0)
