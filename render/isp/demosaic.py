"""Demosaicing through colour-demosaicing: a method table and one front function."""

from __future__ import annotations

import numpy as np


def _methods() -> dict:
    import colour_demosaicing as cd  # imports colour-science: only when an image is developed

    return {
        "bilinear": cd.demosaicing_CFA_Bayer_bilinear,
        "malvar2004": cd.demosaicing_CFA_Bayer_Malvar2004,
        "menon2007": cd.demosaicing_CFA_Bayer_Menon2007,
    }


#: the ``[isp] demosaic`` names
METHODS = ("bilinear", "malvar2004", "menon2007")

#: mirror padding (pixels, even) around the mosaic while demosaicing: SciPy's
#: "reflect" border of colour-demosaicing's convolutions repeats the edge pixel,
#: which puts the wrong colours next to it and leaves fringes 1-2 px wide;
#: numpy's "reflect" (x[-k] = x[k]) keeps every pixel's Bayer colour
PAD_PX = 4


def demosaic(raw: np.ndarray, pattern: str, method: str = "malvar2004") -> np.ndarray:
    """Full-colour image from a Bayer mosaic.

    Parameters
    ----------
    raw : ndarray (H, W) float
        Linear mosaic (black level removed).
    pattern : {"RGGB", "BGGR", "GRBG", "GBRG", "none"}
        ``"none"`` (monochrome) repeats the mosaic in all three channels.
    method : {"bilinear", "malvar2004", "menon2007"}
        Bilinear interpolation; Malvar, He and Cutler (2004) gradient-corrected
        linear interpolation; Menon, Andriani and Calvagno (2007) directional
        interpolation with a posteriori decision.

    Returns
    -------
    ndarray (H, W, 3) float
    """
    if method not in METHODS:
        raise ValueError(f"unknown demosaicing method {method!r} (one of {', '.join(METHODS)})")
    if pattern == "none":
        return np.repeat(np.asarray(raw)[:, :, None], 3, axis=2)
    padded = np.pad(np.asarray(raw), PAD_PX, mode="reflect")
    return _methods()[method](padded, pattern)[PAD_PX:-PAD_PX, PAD_PX:-PAD_PX]
