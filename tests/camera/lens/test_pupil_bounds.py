"""The exit-pupil boxes hold the whole beam at every aperture, small stops included.

Rays leave each sensor point only towards its radial bin's box on the rear
plane (:attr:`LensSystem.pupil_bounds`, pbrt-style), so a box that misses
part of the beam loses that light from the image and from the relative
illumination. Two checks, for the shipped lenses from f/8 to f/64:

* brute force: a dense grid over the whole rear element (as wide as the
  search starts, 1.5 times the last semi-diameter), traced from sensor radii
  across the field; every ray that gets through every clear aperture must
  lie inside its bin's box. The grid's cells (0.05-0.1 mm) are finer than
  the f/64 beam (0.3-0.5 mm across on the rear plane), so it finds rays in
  every bin that has any, which is also checked; and the same at 360,
  587.56 and 830 nm (the boxes are the union over the spectral range) for
  the double Gauss at f/2 focused at 0.5 m and the ISETCam lens at f/8;
* against rayoptics: the relative illumination the boxes give (the on-axis
  and off-axis projected solid angle, :func:`analysis.projected_solid_angle`)
  at f/16 matches rayoptics' count of the collimated beam through every
  clear aperture within 2 %, the acceptance criterion's tolerance for
  relative illumination.

A search over the whole rear element alone found no ray at f/22 in the
double Gauss (its 32 x 32 grid has 1 mm cells) and cut the beam at f/16
(relative illumination 1.19 at mid-field): the boxes zoom onto a thin beam,
and look around the chief ray when the first grid misses it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from render.camera.lens import analysis
from render.camera.lens.read import read_prescription
from render.camera.lens.system import D_LINE_NM, PUPIL_BINS, PUPIL_WAVELENGTHS_NM, LensSystem
from tests.camera.lens import rayoptics_ref
from tests.helpers import ROOT

#: brute-force grid across the rear element
GRID = 480


@pytest.mark.parametrize("name", ["double_gauss_50mm.zmx", "wide_22mm.dat", "telephoto_250mm.dat", "fisheye_10mm.dat"])
@pytest.mark.parametrize("f_number", [8.0, 22.0, 64.0])
def test_every_passing_ray_is_inside_its_box(name, f_number):
    system = LensSystem.build(read_prescription(ROOT / "lenses" / name), f_number, math.inf, 0.024, 1000, 750)
    R = 1.5 * system.prescription.surfaces[-1].semi_diameter_mm
    g = -R + 2 * R * (np.arange(GRID) + 0.5) / GRID
    X, Y = np.meshgrid(g, g, indexing="ij")
    bins = [0, PUPIL_BINS // 4, PUPIL_BINS // 2, 3 * PUPIL_BINS // 4, PUPIL_BINS - 1]
    lit = 0
    for j in bins:
        r = (j + 0.5) / PUPIL_BINS * system.r_max_mm
        _, _, ok, _ = system.trace_from_sensor(np.full_like(X, r), 0.0, X, Y, D_LINE_NM)
        x0, x1, y0, y1 = system.pupil_box(r)
        if not ok.any():
            continue
        lit += 1
        inside = (X[ok] >= x0) & (X[ok] <= x1) & (Y[ok] >= y0) & (Y[ok] <= y1)
        assert inside.all(), f"{name} f/{f_number:g} bin {j}: {np.count_nonzero(~inside)} of {ok.sum()} passing rays outside the box"
    assert lit >= 3, f"{name} f/{f_number:g}: the brute force found light in only {lit} of {len(bins)} bins"


@pytest.mark.parametrize("field_deg", [8.0, 12.0, 14.0])
def test_relative_illumination_at_f16_matches_rayoptics(field_deg):
    lens = ROOT / "lenses" / "double_gauss_50mm.zmx"
    system = LensSystem.build(read_prescription(lens), 16.0, math.inf, 0.024, 1000, 750)
    r = float(analysis.radius_at_field(system, D_LINE_NM, [math.radians(field_deg)])[0])
    ours = analysis.projected_solid_angle(system, r) / analysis.projected_solid_angle(system, 0.0)
    ref = rayoptics_ref.relative_illumination(str(lens), 16.0, field_deg)["relative_illumination"]
    print(f"f/16, {field_deg} deg: traced through the pupil boxes {ours:.4f}, rayoptics {ref:.4f}")
    assert abs(ours / ref - 1.0) < 0.02


@pytest.mark.parametrize("name, f_number, focus_m", [("double_gauss_50mm.zmx", 2.0, 0.5), ("dgauss_22deg_50mm.json", 8.0, math.inf)])
def test_the_boxes_hold_the_beam_at_every_wavelength(name, f_number, focus_m):
    # the spectral renderer's range: the boxes are the union over 360, 587.56 and 830 nm; close focus too
    system = LensSystem.build(read_prescription(ROOT / "lenses" / name), f_number, focus_m, 0.024, 1000, 750)
    R = 1.5 * system.prescription.surfaces[-1].semi_diameter_mm
    g = -R + 2 * R * (np.arange(GRID) + 0.5) / GRID
    X, Y = np.meshgrid(g, g, indexing="ij")
    for j in [0, PUPIL_BINS // 3, 2 * PUPIL_BINS // 3, PUPIL_BINS - 1]:
        r = (j + 0.5) / PUPIL_BINS * system.r_max_mm
        x0, x1, y0, y1 = system.pupil_box(r)
        for wavelength in PUPIL_WAVELENGTHS_NM:
            _, _, ok, _ = system.trace_from_sensor(np.full_like(X, r), 0.0, X, Y, wavelength)
            inside = (X[ok] >= x0) & (X[ok] <= x1) & (Y[ok] >= y0) & (Y[ok] <= y1)
            assert inside.all(), f"{name} bin {j} at {wavelength} nm: {np.count_nonzero(~inside)} rays outside the box"
            assert j == PUPIL_BINS - 1 or ok.any()
