"""Diffraction across the field of a real lens (render.sensor.field_psf).

* On axis the pupil of the 50 mm double Gauss at f/8 is an unvignetted
  circle, so the node kernel there must be the pixel-integrated Airy kernel
  of the working f-number (render.sensor.diffraction, the closed form
  integrated over pixels and checked against scipy's dblquad): within 1 %
  of the peak (the pupil grid's stair-stepped edge and the Airy kernel's
  wider truncation differ by less).
* The lens is rotationally symmetric, so the pupil seen from a sensor point
  is symmetric about the meridional plane through it: the kernel is the
  mirror image of its mirror node's, and its moment ellipse has an axis
  along the radius (laws of symmetry, to rounding).
* The spatially varying convolution keeps every source's energy, spreads a
  source on a node by exactly that node's kernel and one midway between two
  nodes by their mean, and leaves a flat field flat (to the kernels' slow
  change across a tile).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from render.camera.lens.read import read_prescription
from render.camera.lens.system import LensSystem
from render.camera.lens.wavefront import wavefront_psf
from render.sensor import diffraction, field_psf
from tests.helpers import ROOT

LENS = ROOT / "lenses" / "double_gauss_50mm.zmx"


@pytest.fixture(scope="module")
def f8():
    # odd sizes: the middle node is on the axis; 6 um pixels: the Airy core spans a few pixels
    system = LensSystem.build(read_prescription(LENS), 8.0, math.inf, 0.006, 601, 401)
    return system, field_psf.field_psfs(system, None, (2, 2))


@pytest.fixture(scope="module")
def wide_open():
    # f/2 on a 36 x 24 mm sensor: the corners see a vignetted "cat's eye" pupil
    system = LensSystem.build(read_prescription(LENS), 2.0, math.inf, 0.06, 601, 401)
    return system, field_psf.field_psfs(system, None, (2, 2))


def test_axis_kernel_is_the_airy_kernel(f8):
    system, fp = f8
    assert fp.nodes_u[1] == system.cx and fp.nodes_v[1] == system.cy
    for c, spectrum in enumerate(fp.spectra):
        airy = diffraction.pixel_psf(spectrum, system.working_f_number, system.pixel_pitch_mm * 1e-3)
        k, h, ha = fp.kernels[c, 1, 1], fp.half_width, airy.half_width
        m = min(h, ha)
        ours, ref = k[h - m:h + m + 1, h - m:h + m + 1], airy.kernel[ha - m:ha + m + 1, ha - m:ha + m + 1]
        assert np.abs(ours - ref).max() < 0.01 * ref.max()


def _principal_angle_deg(k, radius=None):
    """Angle (from the column axis towards the row axis) of the moment ellipse within ``radius`` samples of the centre."""
    c = k.shape[0] // 2
    v, u = np.mgrid[:k.shape[0], :k.shape[1]] - c
    # within the central lobes: the far rings of a truncated pattern weigh the moments by the window's shape
    w = np.where(np.hypot(u, v) <= (c / 2 if radius is None else radius), k, 0.0)
    suu, svv, suv = (w * u * u).sum(), (w * v * v).sum(), (w * u * v).sum()
    return math.degrees(0.5 * math.atan2(2 * suv, suu - svv)), suu, svv


def test_kernels_follow_the_lens_symmetry(wide_open):
    system, fp = wide_open
    for c in range(3):
        # the node at the left edge mirrors the one at the right edge; top mirrors bottom (to 1e-4 of the peak:
        # each node's pupil grid is laid over the box of passing rays a coarse search found, not mirrored exactly)
        assert np.abs(fp.kernels[c, 1, 0] - fp.kernels[c, 1, 2][:, ::-1]).max() < 1e-4 * fp.kernels[c, 1, 2].max()
        assert np.abs(fp.kernels[c, 0, 1] - fp.kernels[c, 2, 1][::-1, :]).max() < 1e-4 * fp.kernels[c, 2, 1].max()
        # the right-hand edge node looks along the row through the axis: its kernel is symmetric about that row
        k = fp.kernels[c, 1, 2]
        assert np.abs(k - k[::-1, :]).max() < 1e-4 * k.max()
    # the corner's pattern (before the pixels) has an axis of its moment ellipse along the radius to it
    xs, ys = system.sensor_points(fp.nodes_u[2], fp.nodes_v[2])
    p = wavefront_psf(system, float(xs), float(ys), field_psf.REFERENCE_NM, field_psf.PUPIL_SAMPLES, aberrations=False)
    angle, _, _ = _principal_angle_deg(p.psf, radius=p.psf.shape[0] / 16)
    radial = math.degrees(math.atan2(float(ys), float(xs)))
    off = (angle - radial + 90.0) % 180.0 - 90.0
    assert min(abs(off), abs(abs(off) - 90.0)) < 0.5
    # and the vignetted pupil is narrower along the radius, so the pattern is wider along it than across
    _, s_radial, s_across = _principal_angle_deg(fp.kernels[1, 1, 2])  # the right edge: the radius is along u
    assert s_radial > 1.05 * s_across


@pytest.fixture(scope="module")
def small():
    """Kernels of a 41 x 31 image (2 x 2 tiles) for the convolution's checks."""
    system = LensSystem.build(read_prescription(LENS), 2.0, math.inf, 0.3, 41, 31)
    return field_psf.field_psfs(system, None, (2, 2))


def test_a_source_on_a_node_spreads_by_that_nodes_kernel(small):
    fp, h = small, small.half_width
    image = np.zeros((31, 41, 3))
    u, v = int(fp.nodes_u[1]), int(fp.nodes_v[1])
    image[v, u] = 1.0
    out = fp.apply(image)
    for c in range(3):
        assert np.allclose(out[v - h:v + h + 1, u - h:u + h + 1, c], fp.kernels[c, 1, 1], atol=1e-12)
    # midway between the centre node and the right-hand one: their mean kernel
    image[:] = 0.0
    mid = int(round((fp.nodes_u[1] + fp.nodes_u[2]) / 2))
    t = (mid - fp.nodes_u[1]) / (fp.nodes_u[2] - fp.nodes_u[1])
    image[v, mid] = 1.0
    out = fp.apply(image)
    want = (1 - t) * fp.kernels[1, 1, 1] + t * fp.kernels[1, 1, 2]
    assert np.allclose(out[v - h:v + h + 1, mid - h:mid + h + 1, 1], want, atol=1e-12)


def test_energy_is_kept_and_a_flat_field_stays_flat(small):
    fp, h = small, small.half_width
    rng = np.random.default_rng(3)
    image = np.zeros((31, 41, 3))
    image[h:31 - h, h:41 - h] = rng.random((31 - 2 * h, 41 - 2 * h, 3))  # nothing within a kernel of the edges
    out = fp.apply(image)
    assert np.allclose(out.sum(axis=(0, 1)), image.sum(axis=(0, 1)), rtol=1e-12)
    flat = fp.apply(np.ones((31, 41, 3)))
    assert np.abs(flat - 1.0).max() < 1e-3


def _lens_config(scene, psf: str | None) -> dict:
    lens = {"prescription": str(LENS), "f_number": 8.0, "focus_distance_m": 1e6, "diffraction": True}
    if psf is not None:
        lens["diffraction_psf"] = psf
        lens["psf_tiles"] = [2, 2]
    return {"name": "psf", "scene": {"file": str(scene)},
            "camera": {"model": "lens", "width": 61, "height": 41, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0], "lens": lens},
            "sensor": {"pixel_pitch_um": 3.0}}


def test_the_sensor_stage_applies_the_field_kernels(tmp_path):
    """Through a config: a point on the axis spreads as the Airy kernel does; the frame's JSON names the field PSF."""
    from render.api import load_config
    from render.sensor.channels import rgb_channels
    from render.sensor.model import diffraction_psfs, photon_rates, simulate
    from tests.helpers import write

    scene = write(tmp_path / "scene.toml", '[[objects]]\nshape = "sphere"\nradius = 0.1\nposition = [0.0, 0.0, -2.0]\n')
    radiance = np.zeros((41, 61, 3), np.float32)
    radiance[20, 30] = 1.0  # the pixel on the axis (cx, cy = 30, 20)
    rates = {}
    for psf in (None, "field"):
        loaded = load_config(_lens_config(scene, psf))
        psfs = diffraction_psfs(loaded.camera, loaded.cfg.sensor, rgb_channels())
        assert isinstance(psfs, field_psf.FieldPSFs) == (psf == "field")
        rates[psf] = photon_rates(radiance, loaded.camera, loaded.cfg.sensor, rgb_channels(), psfs)[0]
    assert np.abs(rates["field"] - rates[None]).max() < 0.01 * rates[None].max()
    frame = simulate(radiance, loaded.camera, loaded.cfg.sensor, np.random.default_rng(0), rgb_channels(), with_diffraction=True)
    record = frame.metadata["diffraction"]
    assert record["tiles"] == [2, 2] and record["half_width_px"] == psfs.half_width
