"""What a rendered channel means in photons, for both Mitsuba variants.

RGB variant (``llvm_ad_rgb``): each channel is a *band radiance* in
W m^-2 sr^-1, the spectral radiance integrated over one band of 100 nm:
R 600-700 nm, G 500-600 nm, B 400-500 nm (the scene format's "radiance per
channel"). Its photons are counted at the band centre, 650, 550 and 450 nm:
exact for a spectrum that is flat within each band. The colour filters are
ideal boxes over these bands, so linear sRGB white (1, 1, 1) is the
camera's white up to the photon energies, and no colour correction is needed.

Spectral variant (``llvm_ad_spectral``): Mitsuba's ``specfilm`` integrates
the spectral radiance ``L(lambda)`` (W m^-2 sr^-1 nm^-1) against per-channel
weights. The channel curves ``S_c(lambda)`` (``[sensor] sensitivities``: a
colour-science camera, a CSV file, or by default the three boxes above) are
taken as relative quantum efficiencies, scaled so that their largest value
over all channels is 1 (``quantum_efficiency`` is then the peak QE). The
film weight is ``S_c(lambda) * lambda / 1 um``, so a channel holds
``V_c = integral L S_c lambda / 1 um dlambda`` and its photon count is
``V_c * 1e-6 m / (h c)`` per unit of etendue and time: photons weighted by
the channel's relative QE.

``cfa = "none"`` is a monochrome sensor without colour filters: every pixel
collects the photons of all three channels (RGB: the whole 400-700 nm band;
spectral: the sum of the curves, rescaled so that its peak is 1).
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import KeyedError

#: Planck constant (J s) and speed of light (m/s), exact SI values
H_PLANCK = 6.62607015e-34
C_LIGHT = 299_792_458.0

CHANNEL_NAMES = ("R", "G", "B")
#: RGB variant: the band of each channel (nm) and the wavelength its photons are counted at
RGB_BANDS_NM = ((600.0, 700.0), (500.0, 600.0), (400.0, 500.0))
RGB_WAVELENGTHS_NM = (650.0, 550.0, 450.0)

#: spectral film weights are S_c(lambda) * lambda / this (nm): a dimensionless number near 0.5
_LAMBDA_UNIT_NM = 1000.0


@dataclass(frozen=True)
class Sensitivities:
    """Relative quantum-efficiency curves of the three channels.

    Attributes
    ----------
    name : str
        Where they came from (camera name, CSV path or "box").
    wavelengths_nm : ndarray (n,)
        Strictly increasing.
    curves : ndarray (3, n)
        R, G, B; the largest value of all three is 1.
    """

    name: str
    wavelengths_nm: np.ndarray
    curves: np.ndarray

    def film_weights(self) -> np.ndarray:
        """``S_c(lambda) * lambda / 1 um``: the specfilm curves, (3, n)."""
        return self.curves * (self.wavelengths_nm / _LAMBDA_UNIT_NM)[None, :]

    @property
    def mono_scale(self) -> float:
        """``1 / max(sum_c S_c)``: a filterless pixel's QE curve peaks at 1."""
        return float(1.0 / self.curves.sum(axis=0).max())


def _frozen(sens: Sensitivities) -> Sensitivities:
    """Read-only arrays: :func:`load_sensitivities` hands the same object to every caller."""
    sens.wavelengths_nm.flags.writeable = sens.curves.flags.writeable = False
    return sens


def box_sensitivities() -> Sensitivities:
    """The RGB variant's ideal band filters as curves (the spectral default).

    Each step is a ramp 1e-3 nm wide (an irregular spectrum needs increasing
    wavelengths); the bands overlap nowhere.
    """
    eps = 1e-3
    wl = np.array([400.0, 500.0, 500.0 + eps, 600.0, 600.0 + eps, 700.0])
    curves = np.array([[0, 0, 0, 0, 1, 1],   # R 600-700
                       [0, 0, 1, 1, 0, 0],   # G 500-600
                       [1, 1, 0, 0, 0, 0]],  # B 400-500
                      float)
    return _frozen(Sensitivities("box", wl, curves))


def _normalised(name, wl, curves, key) -> Sensitivities:
    wl = np.asarray(wl, float)
    curves = np.asarray(curves, float)
    if wl.size < 2 or np.any(np.diff(wl) <= 0):
        raise KeyedError(key, f"{name}: wavelengths must be strictly increasing, at least two of them")
    if wl[0] <= 0:
        raise KeyedError(key, f"{name}: wavelengths must be > 0 nm (got {wl[0]:g})")
    if not np.all(np.isfinite(curves)) or np.any(curves < 0):
        raise KeyedError(key, f"{name}: sensitivities must be finite and >= 0")
    for c, row in zip(CHANNEL_NAMES, curves):
        if not np.any(row > 0):
            raise KeyedError(key, f"{name}: channel {c} is zero at every wavelength")
    return _frozen(Sensitivities(name, wl, curves / curves.max()))


def _from_csv(path: Path, key: str) -> Sensitivities:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise KeyedError(key, f"no such file '{path}'")
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise KeyedError(key, f"cannot read '{path}' ({getattr(e, 'strerror', None) or e})")
    rows = []
    for n, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        try:
            values = [float(x) for x in row]
        except ValueError:
            if not rows:  # a header line
                continue
            raise KeyedError(key, f"{path.name} line {n}: not numbers: {','.join(row)[:60]!r}")
        if len(values) != 4:
            raise KeyedError(key, f"{path.name} line {n}: expected 4 columns (wavelength_nm, r, g, b), got {len(values)}")
        rows.append(values)
    if not rows:
        raise KeyedError(key, f"{path.name}: no data rows (expected wavelength_nm, r, g, b)")
    a = np.array(rows)
    return _normalised(path.name, a[:, 0], a[:, 1:].T, key)


def _from_colour(name: str, key: str) -> Sensitivities:
    import colour

    known = colour.characterisation.MSDS_CAMERA_SENSITIVITIES
    if name not in known:
        raise KeyedError(key, f"unknown camera {name!r}: give a CSV file (wavelength_nm, r, g, b) or one of {', '.join(sorted(known.keys()))}")
    msds = known[name]
    return _normalised(name, msds.wavelengths, msds.values.T, key)


def is_csv(spec: str) -> bool:
    return spec.lower().endswith(".csv")


@functools.lru_cache(maxsize=8)
def load_sensitivities(spec: str | None, key: str = "sensor.sensitivities") -> Sensitivities:
    """The curves named by ``[sensor] sensitivities``.

    Parameters
    ----------
    spec : str or None
        ``None``: the box bands; a name ending in ``.csv``: a file of rows
        ``wavelength_nm, r, g, b`` (a header line and ``#`` comments
        allowed), already resolved to an absolute path; otherwise a key of
        ``colour.characterisation.MSDS_CAMERA_SENSITIVITIES``.

    Raises
    ------
    KeyedError
        An unknown camera, an unreadable or malformed file.
    """
    if spec is None:
        return box_sensitivities()
    if is_csv(spec):
        return _from_csv(Path(spec), key)
    return _from_colour(spec, key)


@dataclass(frozen=True)
class Channels:
    """How channel values become photons, and the camera's native white.

    Attributes
    ----------
    spectral : bool
    photons_per_unit : ndarray (3,)
        Photons per unit channel value per (W m^-2 per W m^-2 sr^-1) of
        irradiance factor, per m^2 of pixel, per second: multiply by
        ``pi T / (4 N^2) * A * t``.
    mono_scale : float
        Factor on the summed photons of a filterless (``cfa = "none"``) pixel.
    camera_white : ndarray (3,)
        Relative raw response of each channel to a perfect white under D65
        (RGB variant: to linear sRGB (1, 1, 1)), largest 1.
    sensitivities : Sensitivities or None
        The spectral curves.
    """

    spectral: bool
    photons_per_unit: np.ndarray
    mono_scale: float
    camera_white: np.ndarray
    sensitivities: Sensitivities | None = None

    def describe(self) -> dict:
        """For the frame's JSON."""
        if not self.spectral:
            return {"meaning": "band radiance W m^-2 sr^-1",
                    **{c: {"band_nm": list(b), "photon_wavelength_nm": w} for c, b, w in zip(CHANNEL_NAMES, RGB_BANDS_NM, RGB_WAVELENGTHS_NM)}}
        return {"meaning": "integral of spectral radiance x relative QE x lambda / 1 um (W m^-2 sr^-1 um)",
                "sensitivities": self.sensitivities.name}


def _d65(wavelengths_nm):
    import colour

    sd = colour.SDS_ILLUMINANTS["D65"]
    return np.interp(wavelengths_nm, sd.wavelengths, sd.values, left=0.0, right=0.0)


def camera_response(sens: Sensitivities, spectra: np.ndarray, wavelengths_nm: np.ndarray) -> np.ndarray:
    """Relative photon-weighted responses ``integral spectrum S_c lambda dlambda``, (m, 3).

    ``spectra`` (m, k) on ``wavelengths_nm`` (k,), 1 nm apart or finer;
    the curves are interpolated onto that grid.
    """
    curves = np.stack([np.interp(wavelengths_nm, sens.wavelengths_nm, c, left=0.0, right=0.0) for c in sens.curves])
    weights = curves * wavelengths_nm[None, :]
    return np.atleast_2d(spectra) @ weights.T


def rgb_channels() -> Channels:
    """The RGB variant's channels: band radiances counted at the band centres."""
    q = np.array([w * 1e-9 / (H_PLANCK * C_LIGHT) for w in RGB_WAVELENGTHS_NM])
    return Channels(False, q, 1.0, q / q.max())


def channels_for(cfg: Any) -> Channels:
    """The :class:`Channels` of a validated config (a :class:`render.config.Config`, ``cfg.sensor`` set)."""
    if cfg.render.variant != "llvm_ad_spectral":
        return rgb_channels()
    hc = H_PLANCK * C_LIGHT
    sens = load_sensitivities(cfg.sensor.sensitivities)
    q = np.full(3, (_LAMBDA_UNIT_NM * 1e-9) / hc)
    wl = np.arange(300.0, 831.0)
    white = camera_response(sens, _d65(wl)[None, :], wl)[0]
    return Channels(True, q, sens.mono_scale, white / white.max(), sens)
