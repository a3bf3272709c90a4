"""EMVA 1288 photon-transfer analysis of the sensor model by the ``emva1288`` reference implementation.

A series of uniform fields is exposed through :func:`render.sensor.model.simulate`
(no Mitsuba: a flat field's radiance is the constant ``L`` everywhere),
written as 16-bit TIFFs with the descriptor file ``emva1288`` reads, and
analysed by it. The photon counts in the descriptor come from the textbook
camera equation computed here with SciPy's constants, so the QE check also
checks the photometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants as const
import tifffile

from render.camera.model import CameraModel
from render.seeds import FrameSeeds
from render.sensor.config import SensorCfg, VignettingCfg
from render.sensor.model import simulate

W, H = 256, 256
L_BAND = 1.0  # W m^-2 sr^-1 in each of the three 100 nm bands
BAND_CENTRES_M = (650e-9, 550e-9, 450e-9)  # the documented photon wavelengths of R, G, B
SENSOR = SensorCfg(
    pixel_pitch_um=5.0, f_number=2.8, quantum_efficiency=0.55, full_well_e=12000.0, read_noise_e=3.0,
    dark_current_e_per_s=50.0, prnu=0.01, dsnu_e=2.0, system_gain_dn_per_e=0.3, bit_depth=12,
    black_level_dn=100, cfa="none", fpn_seed=7, vignetting=VignettingCfg(natural=False),
)
STEPS = 20           # exposure steps of the temporal series (EMVA 1288 asks for 50, at least 14 here)
SPATIAL_FRAMES = 16  # images averaged for the spatial (non-uniformity) measurement


def camera():
    K = np.array([[400.0, 0.0, (W - 1) / 2], [0.0, 400.0, (H - 1) / 2], [0.0, 0.0, 1.0]])
    return CameraModel("pinhole", W, H, K, np.zeros(8), np.eye(3), np.zeros(3))


def photons_per_second() -> float:
    """mu_p / t of a monochrome pixel: pi L / (4 N^2) A lambda / (h c), summed over the three bands."""
    N, A = SENSOR.f_number, (SENSOR.pixel_pitch_um * 1e-6) ** 2
    E = math.pi * L_BAND / (4 * N * N)
    return sum(E * A * lam / (const.h * const.c) for lam in BAND_CENTRES_M)


@pytest.fixture
def emva(monkeypatch):
    """The emva1288 package with its NumPy 1 names restored for the test's duration."""
    # emva1288 1.0.2 calls np.asfarray (removed in NumPy 2.0) and np.int (removed in 1.24)
    monkeypatch.setattr(np, "asfarray", lambda a, dtype=float: np.asarray(a, dtype=dtype), raising=False)
    monkeypatch.setattr(np, "int", int, raising=False)
    from emva1288.process import Data1288, LoadImageData, ParseEmvaDescriptorFile, Results1288

    return ParseEmvaDescriptorFile, LoadImageData, Data1288, Results1288


def write_series(folder):
    """Expose the series, write the TIFFs and the descriptor; return its path."""
    cam = camera()
    bright = np.full((H, W, 3), L_BAND, np.float32)
    dark = np.zeros((H, W, 3), np.float32)
    rate = photons_per_second()
    t_sat = SENSOR.full_well_e / (SENSOR.quantum_efficiency * rate)
    frame = iter(range(10**6))

    def shots(radiance, t, n):
        names = []
        cfg = SENSOR.model_copy(update={"exposure_s": float(t)})
        for _ in range(n):
            k = next(frame)
            raw = simulate(radiance, cam, cfg, FrameSeeds(1, k).noise_rng()).raw
            name = f"img{k:04d}.tif"
            tifffile.imwrite(folder / name, raw)
            names.append(name)
        return names

    lines = [f"n {SENSOR.bit_depth} {W} {H}"]
    # temporal: a bright pair and a dark pair per exposure, up to 1.3x the saturation exposure
    for t in np.linspace(0.02, 1.3, STEPS) * t_sat:
        ns = t * 1e9
        lines.append(f"b {ns:.3f} {rate * t:.6f}")
        lines += [f"i {n}" for n in shots(bright, t, 2)]
        lines.append(f"d {ns:.3f}")
        lines += [f"i {n}" for n in shots(dark, t, 2)]
    # spatial: stacks of bright and dark frames at half the saturation exposure
    t = 0.5 * t_sat
    lines.append(f"b {t * 1e9:.3f} {rate * t:.6f}")
    lines += [f"i {n}" for n in shots(bright, t, SPATIAL_FRAMES)]
    lines.append(f"d {t * 1e9:.3f}")
    lines += [f"i {n}" for n in shots(dark, t, SPATIAL_FRAMES)]
    path = folder / "descriptor.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_emva1288_recovers_the_configured_sensor(tmp_path, emva):
    Parse, Load, Data, Results = emva
    descriptor = write_series(tmp_path)
    parser = Parse(str(descriptor))
    data = Data(Load(parser.images, path=str(tmp_path)).data)
    res = Results(data.data, pixel_area=SENSOR.pixel_pitch_um ** 2)

    measured = {
        "K": (res.K, SENSOR.system_gain_dn_per_e),
        "QE": (res.QE / 100.0, SENSOR.quantum_efficiency),
        "dark noise": (res.sigma_d, SENSOR.read_noise_e),
        "DSNU1288": (res.DSNU1288, SENSOR.dsnu_e),
        "PRNU1288": (res.PRNU1288 / 100.0, SENSOR.prnu),
    }
    errors = {k: abs(m / c - 1.0) for k, (m, c) in measured.items()}
    print("EMVA 1288:", {k: f"{m:.5g} (configured {c:g}, {100 * errors[k]:.2f} %)" for k, (m, c) in measured.items()})
    # the issue's tolerances; the estimates' own scatter here is about 0.5 % for K
    # (variance of 65536-pixel differences), below 1 % for the others
    assert errors["K"] < 0.02
    assert errors["QE"] < 0.03
    assert errors["dark noise"] < 0.05
    assert errors["DSNU1288"] < 0.10
    assert errors["PRNU1288"] < 0.10
    # the series reaches saturation: the variance peak is inside the series, not at its end
    assert res.index_u_ysat < STEPS - 1
