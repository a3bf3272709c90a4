"""Fixed-pattern noise of one camera: PRNU (gain) and DSNU (offset) patterns.

The patterns depend on ``fpn_seed`` and the sensor size only, never on a
frame's seed: every frame of a camera shares them. They are drawn as
standard normals from ``SeedSequence([FPN_TAG, fpn_seed, width, height])``
and scaled by ``prnu`` and ``dsnu_e``, so changing an amplitude scales the
same pattern. Temporal noise (shot, dark current, read) is drawn in
:func:`render.sensor.model.expose` from the frame's own Generator.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .config import SensorCfg

#: keeps the pattern's seed sequence apart from every frame's [seed, frame_index]
FPN_TAG = 0x46504E  # "FPN"


@functools.lru_cache(maxsize=4)
def _standard_patterns(fpn_seed: int, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(np.random.SeedSequence([FPN_TAG, int(fpn_seed), int(width), int(height)]))
    gain = rng.standard_normal((height, width), dtype=np.float32)
    offset = rng.standard_normal((height, width), dtype=np.float32)
    gain.flags.writeable = offset.flags.writeable = False  # cached: shared by every frame
    return gain, offset


def fixed_pattern(sensor: SensorCfg, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """PRNU gain and DSNU offset of every pixel.

    Parameters
    ----------
    sensor : render.config.SensorCfg
        ``prnu`` (fraction, 1 sigma), ``dsnu_e`` (electrons, 1 sigma), ``fpn_seed``.
    height, width : int

    Returns
    -------
    gain : ndarray (H, W) float32
        ``1 + prnu * z`` (at least 0): multiplies the photoelectrons.
    offset_e : ndarray (H, W) float32
        ``dsnu_e * z'`` electrons, added at read-out.
    """
    z_gain, z_offset = _standard_patterns(sensor.fpn_seed, height, width)
    gain = np.maximum(np.float32(1.0) + np.float32(sensor.prnu) * z_gain, np.float32(0.0))
    return gain, np.float32(sensor.dsnu_e) * z_offset
