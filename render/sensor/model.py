"""The linear EMVA 1288 camera model: radiance (H, W, 3) to a raw mosaic in DN.

Per pixel, for an exposure ``t``:

1. photons ``mu_p = pi L T / (4 N^2) cos^4(theta) RI A t / (h c / lambda)``
   through the pixel's colour filter (:mod:`.photometry`, :mod:`.channels`,
   :mod:`.cfa`); with ``camera.lens.diffraction`` each channel's irradiance
   is first convolved with its diffraction PSF (:mod:`.diffraction`); times
   the pixel's angular response and spread by crosstalk (:mod:`.pixel`);
2. mean electrons ``mu_e = eta mu_p g + I_dark t`` with the PRNU gain ``g``
   (:mod:`.noise`) and the dark current ``I_dark``;
3. temporal noise: the collected charge is ``Poisson(mu_e)`` (shot noise and
   dark-current shot noise in one draw: a sum of independent Poisson counts
   is Poisson), clipped to the full well;
4. read-out: plus the DSNU offset pattern and Gaussian read noise (electrons),
   times the system gain ``K`` (DN/e-), plus the black level, rounded to an
   integer (the ADC) and clipped to ``[0, 2^bits - 1]``.

With ``[sensor] noise = false`` steps 3-4 keep the means: no Poisson, no
read noise, no PRNU or DSNU pattern (the expected image, quantised).
Random numbers: the fixed pattern from ``fpn_seed`` only, temporal noise
from the ``rng`` passed in (the frame's :meth:`render.seeds.FrameSeeds.noise_rng`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from . import cfa, diffraction, photometry, pixel
from .channels import CHANNEL_NAMES, Channels, rgb_channels
from .exposure import auto_exposure
from .noise import fixed_pattern

if TYPE_CHECKING:
    from ..camera.model import CameraModel
    from .config import SensorCfg

#: mean photoelectrons are capped here before the Poisson draw (far above any
#: full well; keeps a non-finite or absurd radiance from breaking the draw)
_MAX_MEAN_E = 1e12


@dataclass
class SensorFrame:
    """One exposure read out.

    Attributes
    ----------
    raw : ndarray (H, W) uint16
        The mosaic in DN, black level included.
    exposure_s : float
    pattern : str
        CFA pattern or ``"none"``.
    black_level_dn, white_level_dn : int
        Black level, and the DN of a pixel at full well (at most the ADC's
        full scale ``2^bits - 1``).
    metadata : dict
        What the frame's JSON records under ``sensor``.
    """

    raw: np.ndarray
    exposure_s: float
    pattern: str
    black_level_dn: int
    white_level_dn: int
    metadata: dict = field(default_factory=dict)


def white_level(sensor: SensorCfg) -> int:
    """DN of a full well: ``round(black + K full_well)``, at most ``2^bits - 1``."""
    full_scale = (1 << sensor.bit_depth) - 1
    return int(min(full_scale, round(sensor.black_level_dn + sensor.system_gain_dn_per_e * sensor.full_well_e)))


def temporal_variance_e(signal_e: np.ndarray, exposure_s: float, sensor: SensorCfg) -> np.ndarray:
    """Variance (electrons^2) of the temporal noise of pixels whose mean photoelectrons are ``signal_e``.

    Shot noise of the signal and of the dark current (Poisson), read noise
    and the ADC's quantisation ``1 / (12 K^2)`` (EMVA 1288's linear model); the
    fixed pattern (PRNU, DSNU) is not temporal.
    """
    K = sensor.system_gain_dn_per_e
    return np.asarray(signal_e, np.float64) + sensor.dark_current_e_per_s * exposure_s + sensor.read_noise_e ** 2 + 1.0 / (12.0 * K * K)


def diffraction_psfs(cam: CameraModel, sensor: SensorCfg, channels: Channels):
    """The R, G, B diffraction kernels of a camera.

    At its photometric (working) f-number and the sensor's pitch
    (:func:`render.sensor.diffraction.channel_psfs`, a tuple), or for a real
    lens with ``camera.lens.diffraction_psf = "field"`` the field-varying
    kernels of its exit pupil (:class:`render.sensor.field_psf.FieldPSFs`).
    """
    if cam.diffraction_tiles is not None:
        from . import field_psf

        return field_psf.cached_field_psfs(cam.lens_system, channels.sensitivities, cam.diffraction_tiles)
    N, _ = photometry.photometric_f_number(cam, sensor)
    return diffraction.channel_psfs(channels.sensitivities, N, sensor.pixel_pitch_um * 1e-6)


def photon_rates(radiance: np.ndarray, cam: CameraModel, sensor: SensorCfg, channels: Channels,
                 psfs: tuple[diffraction.ChannelPSF, ...] | None = None) -> tuple[np.ndarray, np.ndarray, float, str]:
    """Mean photons per second reaching every pixel through its filter.

    Parameters
    ----------
    radiance : ndarray (H, W, 3)
        Channel values (:mod:`render.sensor.channels`); negative and NaN
        values count as 0.
    cam : render.camera.model.CameraModel
    sensor : render.config.SensorCfg
    channels : Channels
    psfs : tuple of diffraction.ChannelPSF, optional
        With ``camera.lens.diffraction`` (:func:`diffraction_psfs`): each
        channel's irradiance, vignetting included, is convolved with its
        kernel before the CFA.

    Returns
    -------
    rate : ndarray (H, W) float32
        Photons per second of each pixel (after the CFA, the pixel's angular
        response and crosstalk: :mod:`render.sensor.pixel`).
    channel_rate : ndarray (3,) float64
        Mean photons per second per pixel of each channel (angular response
        included, crosstalk not: it moves signal between channels), as if every pixel
        carried that channel's filter.
    f_number : float
    f_number_source : str
    """
    N, source = photometry.photometric_f_number(cam, sensor)
    area = (sensor.pixel_pitch_um * 1e-6) ** 2
    per_unit = photometry.irradiance_per_radiance(N, sensor.lens_transmittance) * area * channels.photons_per_unit
    L = np.nan_to_num(np.asarray(radiance, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    np.maximum(L, 0.0, out=L)
    ri = photometry.relative_illumination(cam, sensor.vignetting)
    accept = pixel.response_map(cam, sensor.pixel)
    if psfs is not None:  # diffraction acts on the irradiance in the image plane, so after the vignetting
        irradiance = L * ri[..., None].astype(np.float64) * per_unit
        blurred = diffraction.apply(irradiance, psfs) if isinstance(psfs, tuple) else psfs.apply(irradiance)
        if accept is not None:  # ... and the pixel's angular response on what reaches the pixel, after the blur
            blurred *= accept[..., None]
        channel_rate = blurred.mean(axis=(0, 1))
        rate = cfa.mosaic(blurred.astype(np.float32), sensor.cfa, channels.mono_scale)
        return pixel.apply_crosstalk(rate, sensor.crosstalk), channel_rate, N, source
    if accept is not None:
        ri = ri * accept
    channel_rate = np.einsum("hwc,hw->c", L, ri, dtype=np.float64) / ri.size * per_unit
    rate = cfa.mosaic(L * per_unit.astype(np.float32), sensor.cfa, channels.mono_scale)
    rate *= ri
    return pixel.apply_crosstalk(rate, sensor.crosstalk), channel_rate, N, source


def expose(photon_rate: np.ndarray, exposure_s: float, sensor: SensorCfg, rng: np.random.Generator) -> np.ndarray:
    """Electrons to DN: one exposure of the mosaic, noise and ADC included.

    Parameters
    ----------
    photon_rate : ndarray (H, W)
        Mean photons per second of every pixel.
    exposure_s : float
    sensor : render.config.SensorCfg
    rng : numpy.random.Generator
        Temporal noise (unused with ``sensor.noise = false``).

    Returns
    -------
    ndarray (H, W) uint16
    """
    H, W = photon_rate.shape
    t = np.float32(exposure_s)
    mean_e = np.asarray(photon_rate, np.float32) * (np.float32(sensor.quantum_efficiency) * t)
    if sensor.noise:
        gain, offset = fixed_pattern(sensor, H, W)
        mean_e *= gain
    mean_e += np.float32(sensor.dark_current_e_per_s) * t
    np.minimum(mean_e, _MAX_MEAN_E, out=mean_e)
    if sensor.noise:
        electrons = rng.poisson(mean_e).astype(np.float32)
    else:
        electrons = mean_e
    np.minimum(electrons, np.float32(sensor.full_well_e), out=electrons)
    if sensor.noise:
        electrons += offset
        if sensor.read_noise_e > 0:
            electrons += np.float32(sensor.read_noise_e) * rng.standard_normal((H, W), dtype=np.float32)
    dn = electrons
    dn *= np.float32(sensor.system_gain_dn_per_e)
    dn += np.float32(sensor.black_level_dn)
    np.rint(dn, out=dn)
    np.clip(dn, 0.0, float((1 << sensor.bit_depth) - 1), out=dn)
    return dn.astype(np.uint16)


def simulate(radiance: np.ndarray, cam: CameraModel, sensor: SensorCfg, rng: np.random.Generator, channels: Channels | None = None,
             with_diffraction: bool = False) -> SensorFrame:
    """The whole sensor stage for one frame.

    Parameters
    ----------
    radiance : ndarray (H, W, 3) float
        Rendered channel values (RGB variant: band radiance, W m^-2 sr^-1).
    cam : render.camera.model.CameraModel
        Intrinsics (for ``cos^4``), model and lens (for the f-number).
    sensor : render.config.SensorCfg
    rng : numpy.random.Generator
        The frame's temporal-noise Generator.
    channels : Channels, optional
        How channel values become photons; the RGB variant's by default.
    with_diffraction : bool
        ``camera.lens.diffraction``: convolve each channel with its
        diffraction PSF (:mod:`render.sensor.diffraction`).

    Returns
    -------
    SensorFrame
    """
    channels = channels or rgb_channels()
    psfs = diffraction_psfs(cam, sensor, channels) if with_diffraction else None
    rate, channel_rate, N, source = photon_rates(radiance, cam, sensor, channels, psfs)
    auto = None
    if sensor.exposure_s == "auto":
        exposure_s, auto = auto_exposure(rate * np.float32(sensor.quantum_efficiency), sensor)
    else:
        exposure_s = float(sensor.exposure_s)
    raw = expose(rate, exposure_s, sensor, rng)
    white = white_level(sensor)
    meta = {
        "parameters": sensor.model_dump(),
        "exposure_s": exposure_s,
        "auto_exposure": auto,
        "f_number": N,
        "f_number_source": source,
        "pixel_area_um2": sensor.pixel_pitch_um ** 2,
        "cfa": sensor.cfa,
        "black_level_dn": int(sensor.black_level_dn),
        "white_level_dn": white,
        "bit_depth": sensor.bit_depth,
        "mean_photons_per_pixel": {c: float(v * exposure_s) for c, v in zip(CHANNEL_NAMES, channel_rate)},
        "channels": channels.describe(),
        "diffraction": None if psfs is None else diffraction.describe(psfs, source) if isinstance(psfs, tuple) else psfs.describe(),
        "pixel": pixel.describe(cam, sensor.pixel, sensor.crosstalk, pixel.response_map(cam, sensor.pixel)),
    }
    return SensorFrame(raw, exposure_s, sensor.cfa, int(sensor.black_level_dn), white, meta)
