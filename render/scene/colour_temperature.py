"""A light's colour from its colour temperature: the blackbody's linear sRGB at a given luminance.

The renderer's RGB is linear sRGB (ITU-R BT.709 primaries, D65 white):
Mitsuba's RGB variants multiply these three numbers, and the image
pipeline develops them as such (:mod:`render.isp.encode`). A blackbody of
``T`` kelvin (Planck's law, ``colour.sd_blackbody``) is integrated against
the CIE 1931 2-degree observer (``colour.sd_to_XYZ``, 360-780 nm in 1 nm
steps) and converted to linear sRGB without chromatic adaptation
(``colour.XYZ_to_RGB``), so the light keeps its own chromaticity: 6500 K
is not exactly the sRGB white (D65 lies off the Planckian locus), 2700 K is
orange. Below about 1900 K the locus leaves the sRGB gamut; the negative
blue is clipped to 0 (the luminance is kept, the chromaticity is then the
gamut's nearest in blue).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: the temperatures a light may take (kelvin): the CIE's Planckian-locus range and beyond
TEMPERATURE_RANGE_K = (1000.0, 40000.0)
#: luminance weights of linear sRGB (the Y row of colour-science's sRGB RGB -> XYZ matrix)
SRGB_LUMINANCE = (0.2126, 0.7152, 0.0722)


@lru_cache(maxsize=4096)
def _unit_rgb(temperature_k: float) -> tuple[float, float, float]:
    import colour

    shape = colour.SpectralShape(360, 780, 1)  # the observer's own range (sd_to_XYZ aligns to it)
    with np.errstate(divide="ignore", over="ignore"):  # exp overflows to inf in the far blue of a cold body: radiance 0
        sd = colour.sd_blackbody(temperature_k, shape)
    xyz = colour.sd_to_XYZ(sd, method="Integration")
    xyz = xyz / xyz[1]
    rgb = np.asarray(colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False), float)
    rgb = np.clip(rgb, 0.0, None)
    return tuple(float(c) for c in rgb / np.dot(SRGB_LUMINANCE, rgb))


def blackbody_rgb(temperature_k: float, luminance: float) -> list[float]:
    """Linear sRGB of a blackbody of ``temperature_k`` kelvin whose luminance is ``luminance``.

    Parameters
    ----------
    temperature_k : float
        Colour temperature (K), within :data:`TEMPERATURE_RANGE_K`.
    luminance : float
        ``0.2126 R + 0.7152 G + 0.0722 B`` of the result (the unit of the
        RGB it replaces: W/sr, W/m^2 or W m^-2 sr^-1).

    Returns
    -------
    list of 3 float
    """
    return [luminance * c for c in _unit_rgb(float(temperature_k))]


def luminance_of(rgb) -> float:
    """``0.2126 R + 0.7152 G + 0.0722 B`` of a linear sRGB triple."""
    return float(np.dot(SRGB_LUMINANCE, np.asarray(rgb, float)))
