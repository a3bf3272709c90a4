"""DNG files of the raw mosaic (tifffile with DNG tags), atomic, readable by LibRaw.

One uncompressed IFD holds the uint16 Bayer mosaic with
PhotometricInterpretation CFA and the tags a raw converter needs: DNGVersion 1.4, the CFA layout, BlackLevel, WhiteLevel,
ColorMatrix1 (XYZ to camera for the calibration illuminant D65) and
AsShotNeutral.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import tifffile

from .atomic import atomic_path

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

# TIFF/EP and DNG tag ids (DNG specification 1.4) and TIFF data types
CFA_REPEAT_PATTERN_DIM = 33421
CFA_PATTERN = 33422
DNG_VERSION = 50706
DNG_BACKWARD_VERSION = 50707
UNIQUE_CAMERA_MODEL = 50708
CFA_PLANE_COLOR = 50710
CFA_LAYOUT = 50711
BLACK_LEVEL = 50714
WHITE_LEVEL = 50717
COLOR_MATRIX_1 = 50721
AS_SHOT_NEUTRAL = 50728
CALIBRATION_ILLUMINANT_1 = 50778
PHOTOMETRIC_CFA = 32803
_RATIONAL, _SRATIONAL = 5, 10
#: EXIF LightSource code of D65
ILLUMINANT_D65 = 21
_COLOUR_CODE = {"R": 0, "G": 1, "B": 2}
_DENOMINATOR = 1_000_000


def _rationals(values) -> tuple[int, ...]:
    out = []
    for v in values:
        f = Fraction(float(v)).limit_denominator(_DENOMINATOR)
        out += [f.numerator, f.denominator]
    return tuple(out)


def write_dng(path: str | Path, mosaic: np.ndarray, pattern: str, black_level_dn: int, white_level_dn: int,
              xyz_to_camera: ArrayLike, as_shot_neutral: ArrayLike, camera_model: str = "render camera simulator") -> None:
    """Write the raw mosaic as a DNG, atomically.

    Parameters
    ----------
    path : str or pathlib.Path
    mosaic : ndarray (H, W) uint16
        DN, black level included.
    pattern : {"RGGB", "BGGR", "GRBG", "GBRG"}
        A monochrome sensor has no DNG here (tifffile writes LinearRaw only
        with three samples per pixel); the config check refuses it.
    black_level_dn, white_level_dn : int
    xyz_to_camera : (3, 3) array_like
        ColorMatrix1 (D65).
    as_shot_neutral : (3,) array_like
        Raw camera values of a neutral, largest 1 (the inverse white-balance gains).
    camera_model : str
        UniqueCameraModel.
    """
    mosaic = np.ascontiguousarray(mosaic, dtype=np.uint16)
    tags = [
        (DNG_VERSION, "B", 4, (1, 4, 0, 0), True),
        (DNG_BACKWARD_VERSION, "B", 4, (1, 1, 0, 0), True),
        (UNIQUE_CAMERA_MODEL, "s", 0, camera_model, True),
        (BLACK_LEVEL, "I", 1, int(black_level_dn), True),
        (WHITE_LEVEL, "I", 1, int(white_level_dn), True),
        (COLOR_MATRIX_1, _SRATIONAL, 9, _rationals(np.asarray(xyz_to_camera, float).ravel()), True),
        (AS_SHOT_NEUTRAL, _RATIONAL, 3, _rationals(as_shot_neutral), True),
        (CALIBRATION_ILLUMINANT_1, "H", 1, ILLUMINANT_D65, True),
        (CFA_REPEAT_PATTERN_DIM, "H", 2, (2, 2), True),
        (CFA_PATTERN, "B", 4, tuple(_COLOUR_CODE[c] for c in pattern), True),
        (CFA_PLANE_COLOR, "B", 3, (0, 1, 2), True),
        (CFA_LAYOUT, "H", 1, 1, True),  # rectangular
    ]
    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, mosaic, photometric=PHOTOMETRIC_CFA, subfiletype=0, extratags=tags, metadata=None)
