"""Ghosts of the double Gauss in numpy: pair enumeration, the paraxial analysis, real-ray ghosts against the test's own ABCD analysis.

The reference is ``tests/camera/lens/ghost_ref.py``: the test's own matrix
product (``(y, u)`` rays, mirror as ``n' = -n``) and Fresnel's closed form
at normal incidence, written apart from ``render.camera.lens.ghosts``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from render.camera.lens import ghosts as G
from render.camera.lens.coatings import surface_films
from render.camera.lens.read import read_prescription
from render.camera.lens.system import LensSystem
from render.cli import main
from tests.camera.lens import ghost_ref as ref
from tests.helpers import ROOT

LENS = ROOT / "lenses" / "double_gauss_50mm.zmx"
#: a 96 x 64 full-frame sensor (0.375 mm pixels), f/8, focused far away: the engine test's camera
PITCH_MM, WIDTH, HEIGHT = 0.375, 96, 64
FIELD_DEG, DISTANCE_MM = 5.0, 1e7


@pytest.fixture(scope="module")
def lens():
    system = LensSystem.build(read_prescription(LENS), 8.0, 1e4, PITCH_MM, WIDTH, HEIGHT)
    return system, surface_films(system.prescription, "none")


def light_at(system, field_deg=FIELD_DEG):
    """A point source far in front of the lens at ``field_deg`` below the axis (lens coordinates, mm)."""
    t = math.radians(field_deg)
    return (0.0, -DISTANCE_MM * math.sin(t), system.entrance_pupil_z_mm - DISTANCE_MM * math.cos(t))


def brightest(system, light, count=4):
    """The test's own ranking: energy over the ghost's footprint area on the sensor (floored at a pixel)."""
    rows = []
    for i in range(len(system.surfaces)):
        for j in range(i + 1, len(system.surfaces)):
            if system.prescription.surfaces[i].stop or system.prescription.surfaces[j].stop:
                continue
            fp = ref.ghost_footprint(system.prescription, (i, j), system.sensor_z_mm, light, grid=301)
            if fp is not None:
                rows.append(((i, j), fp[2] * ref.fresnel_factor(system.prescription, (i, j)) / max(fp[3], PITCH_MM) ** 2))
    return [pair for pair, _ in sorted(rows, key=lambda r: -r[1])[:count]]


def test_every_pair_of_reflecting_surfaces_is_a_ghost(lens):
    system, films = lens
    # 11 surfaces, the stop reflects nothing: C(10, 2) pairs
    assert len(G.ghost_pairs(films)) == 45
    assert all(system.prescription.surfaces[k].stop is False for pair in G.ghost_pairs(films) for k in pair)
    assert G.ghost_pairs(surface_films(system.prescription, "none", fresnel=False)) == []
    # the cut-off drops the pairs through the cemented N-SK16 / F2 surface (n 1.6204 against 1.6200: R ~ 1e-8)
    active = G.active_pairs(system, films)
    for pair in G.ghost_pairs(films):
        r = ref.fresnel_factor(system.prescription, pair)
        assert (pair in active) == (r / _transmissions(system, pair) >= G.MIN_PAIR_REFLECTANCE)


def _transmissions(system, pair):
    """The transmittance part of the test's Fresnel factor (what is left when the two reflectances are taken out)."""
    w = 1.0
    for k, reflects, before, after, _ in ref.unfolded_path(system.prescription, pair):
        if before != after and not reflects:
            w *= 1.0 - ((before - after) / (before + after)) ** 2
    return w


def test_paraxial_matrices_match_the_tests_own(lens):
    system, films = lens
    for pair in G.ghost_pairs(films):
        g = G.paraxial_ghost(system, films, pair)
        _, expected = ref.crossings(system.prescription, pair, system.sensor_z_mm)
        # two algebraically equal products of ~30 matrices in float64
        np.testing.assert_allclose(g.matrix, expected, rtol=1e-9, atol=1e-12)
        assert g.energy == pytest.approx(ref.fresnel_factor(system.prescription, pair), rel=1e-9)
        # where the ghost of a point at infinity focuses: y independent of the ray's height
        A, C = expected[0, 0], expected[1, 0]
        assert g.focus_mm == pytest.approx(-A / C, rel=1e-9)


def test_real_ghosts_land_where_the_paraxial_analysis_puts_them(lens):
    """A point source 5 deg off the axis, f/8: each bright ghost's centroid and energy against the paraxial footprint.

    Acceptance (issue 27): within 2 pixels (0.375 mm here) and 10 %. At f/8
    and 5 deg the real rays are close to paraxial: the residue is the
    lens's aberrations over the ghost's beam and the Fresnel factors' change
    with angle (a few degrees of incidence: < 1 % of R).
    """
    system, films = lens
    light = light_at(system)
    pairs = brightest(system, light)
    assert len(pairs) == 4
    for pair in [None, *pairs]:
        (cx, cy), _, omega, _ = ref.ghost_footprint(system.prescription, pair, system.sensor_z_mm, light)
        x, y, power = G.spot(system, films, light, pair, rays=160 * 160)
        assert abs((x * power).sum() / power.sum() - cx) < 2 * PITCH_MM, pair
        assert abs((y * power).sum() / power.sum() - cy) < 2 * PITCH_MM, pair
        assert power.sum() == pytest.approx(omega * ref.fresnel_factor(system.prescription, pair), rel=0.10), pair


def test_ghosts_move_across_the_axis_as_the_paraxial_ratio_says(lens):
    """A ghost's centre scales with the field angle by its height ratio (paraxial: linear in tan(theta))."""
    system, films = lens
    g = G.paraxial_ghost(system, films, (0, 6))
    assert g.height_ratio < 0  # this one crosses the axis: opposite the image
    for field in (2.0, 4.0):
        light = light_at(system, field)
        x, y, power = G.spot(system, films, light, (0, 6), rays=96 * 96)
        image_y = system.first_order.efl_mm * math.tan(math.radians(field))
        # the centroid moves with tan(theta); aberrations at 4 deg and f/8 shift it by < 0.1 mm
        assert (y * power).sum() / power.sum() == pytest.approx(g.height_ratio * image_y, abs=0.1)


def test_render_lens_lists_the_brightest_ghosts(capsys):
    assert main(["lens", str(LENS), "--f-number", "8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ghosts = out["ghosts"]
    assert len(ghosts) == 10
    system = LensSystem.build(read_prescription(LENS), 8.0, 3.0, 36.0 / 600, 600, 400)
    for g in ghosts:
        i, j = (k - 1 for k in g["surfaces"])  # numbered from 1 in the report
        assert g["energy"] == pytest.approx(ref.fresnel_factor(system.prescription, (i, j)), rel=1e-9)
    assert main(["lens", str(LENS), "--f-number", "8"]) == 0
    assert "brightest ghosts" in capsys.readouterr().out


@pytest.mark.parametrize("f_number", [2.0, 64.0])
def test_the_beam_is_found_wide_open_and_stopped_down(f_number):
    """The beam's box is searched from the paraxial beam: at f/64 the entrance pupil (0.8 mm) is ~2 cells of a grid over
    the front element, and the light must still be all found. Energy of the direct path and of the 9-11 ghost, 10 deg off
    the axis, against the test's paraxial footprint (10 %: at f/2 the real beam's vignetting differs from paraxial by a few %)."""
    system = LensSystem.build(read_prescription(LENS), f_number, 1e4, PITCH_MM, WIDTH, HEIGHT)
    films = surface_films(system.prescription, "none")
    light = light_at(system, 10.0)
    for pair in (None, (8, 10)):
        _, _, omega, _ = ref.ghost_footprint(system.prescription, pair, system.sensor_z_mm, light)
        _, _, power = G.spot(system, films, light, pair, rays=96 * 96)
        assert power.sum() == pytest.approx(omega * ref.fresnel_factor(system.prescription, pair), rel=0.10), pair
