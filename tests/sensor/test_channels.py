"""Spectral variant: specfilm channels from camera sensitivities, photons from the spectral camera equation."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import colour
import numpy as np
import scipy.constants as const
import tifffile

from tests.helpers import ROOT

CAMERA = "Nikon 5100 (NPL)"


def test_spectral_flat_field_photons_follow_the_sensitivities(tmp_path):
    # a uniform spectral radiance of 1 W m^-2 sr^-1 nm^-1 from every direction
    (tmp_path / "flat.xml").write_text("""<scene version="3.0.0">
    <emitter type="constant"><spectrum name="radiance" value="1.0"/></emitter>
</scene>""")
    (tmp_path / "cfg.toml").write_text(f"""
[scene]
file = "flat.xml"
[camera]
width = 32
height = 24
fov_deg = 30.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
[render]
variant = "llvm_ad_spectral"
spp = 16
[sensor]
sensitivities = "{CAMERA}"
noise = false
cfa = "RGGB"
f_number = 8.0
exposure_s = 1e-3
bit_depth = 16
system_gain_dn_per_e = 1.0
full_well_e = 60000.0
dark_current_e_per_s = 0.0
black_level_dn = 0
[sensor.vignetting]
natural = false
[outputs]
exr = false
""")
    out = tmp_path / "out"
    # a process of its own: Mitsuba's Python sensor plugin is bound to the variant
    # of the first render in a process, and other tests render in llvm_ad_rgb
    run = subprocess.run([sys.executable, "-m", "render.cli", "image", str(tmp_path / "cfg.toml"), "--out", str(out), "--quiet"],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    raw = tifffile.imread(out / "cfg_raw.tiff").astype(float)
    meta = json.loads((out / "cfg.json").read_text())
    s = meta["sensor"]["parameters"]

    msds = colour.characterisation.MSDS_CAMERA_SENSITIVITIES[CAMERA]
    wl = msds.wavelengths
    curves = msds.values.T / msds.values.max()  # relative QE, peak 1 over all channels
    geometry = math.pi / (4 * 8.0 ** 2) * (s["pixel_pitch_um"] * 1e-6) ** 2 * s["exposure_s"]
    for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], "RGGB"):
        S = curves["RGB".index(c)]
        # photoelectrons = eta * geometry * integral L S lambda / (h c) dlambda (lambda in m, dlambda in nm);
        # Mitsuba interpolates the tabulated S lambda linearly: the trapezoid rule is its exact integral
        expected = s["quantum_efficiency"] * geometry * np.trapezoid(S * wl * 1e-9, wl) / (const.h * const.c)
        block = raw[dy::2, dx::2]
        sem = block.std() / math.sqrt(block.size)  # Monte Carlo noise of the wavelength sampling
        print(f"spectral {c}: {block.mean():.1f} e- (camera equation {expected:.1f}, {100 * (block.mean() / expected - 1):+.2f} %, sem {100 * sem / expected:.2f} %)")
        assert abs(block.mean() - expected) < 5 * sem + 1e-3 * expected, (c, block.mean(), expected, sem)
    assert meta["sensor"]["channels"]["sensitivities"] == CAMERA
    assert not np.allclose(meta["isp"]["colour_matrix"], np.eye(3))
    assert (out / "cfg.png").exists()
