"""The image pipeline: raw DN to linear display sRGB.

1. black level subtracted and the result divided by ``white - black``:
   a full well (or the ADC's full scale, if that comes first) is 1.0;
2. white balance gains on the mosaic (:mod:`.white_balance`);
3. demosaicing (:mod:`.demosaic`);
4. colour correction to linear sRGB (:mod:`.colour`).

:func:`render.isp.encode.srgb_8bit` then clips to [0, 1] and encodes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..sensor import cfa
from .colour import correction_matrix, xyz_to_camera
from .demosaic import demosaic
from .white_balance import gains

if TYPE_CHECKING:
    from ..sensor.channels import Channels
    from ..sensor.model import SensorFrame
    from .config import IspCfg


def develop(frame: SensorFrame, isp: IspCfg, channels: Channels) -> tuple[np.ndarray, dict]:
    """Develop a :class:`render.sensor.model.SensorFrame`.

    Parameters
    ----------
    frame : SensorFrame
    isp : render.config.IspCfg
    channels : render.sensor.channels.Channels

    Returns
    -------
    linear : ndarray (H, W, 3) float
        Display-referred linear sRGB (full well = 1; not clipped).
    info : dict
        For the JSON (and the DNG): ``white_balance_gains``, ``as_shot_neutral``,
        ``demosaic``, ``colour_matrix`` (camera to sRGB), ``xyz_to_camera``
        (DNG ColorMatrix1, D65).
    """
    x = frame.raw.astype(np.float32)
    x -= np.float32(frame.black_level_dn)
    x *= np.float32(1.0 / max(frame.white_level_dn - frame.black_level_dn, 1))
    g = gains(x, frame.pattern, isp.white_balance)
    cfa.scale_channels(x, frame.pattern, g.astype(np.float32))
    rgb = demosaic(x, frame.pattern, isp.demosaic)
    ccm = correction_matrix(channels)
    if frame.pattern != "none" and not np.array_equal(ccm, np.eye(3)):
        rgb = rgb @ ccm.T
    neutral = (1.0 / g) / (1.0 / g).max()
    info = {"demosaic": isp.demosaic, "white_balance": isp.white_balance, "white_balance_gains": g.tolist(),
            "as_shot_neutral": neutral.tolist(), "colour_matrix": ccm.tolist(),
            "xyz_to_camera": xyz_to_camera(channels, ccm).tolist(), "display": "(DN - black) / (white - black), full well = 1.0"}
    return rgb, info
