"""Our camera against Mitsuba's built-in sensors, within Monte Carlo noise.

With a square, centred K the ``opencv_camera`` sensor must render the same
image as Mitsuba's own ``perspective`` (pinhole) and ``thinlens`` (thin lens)
sensors: same Cornell box, integrator, sampler and spp; the built-in sensor
gets ``fov`` from fx (``tan(fov / 2) = (W / 2) / fx`` across the full width),
``aperture_radius = A / 2``, ``focus_distance = s_o`` and ``to_world`` from our
R, t (Mitsuba's camera frame is +x left, +y up, +z forward, so the look-at
uses ``up = -y_cv``).

The statistic (robust to the path tracer's fireflies): each camera renders
the image k = 4 times with independent seeds; per 4 x 4 pixel block and
channel

    z = sum(d) / sqrt(sum(v)),  d = mean_k(ours) - mean_k(builtin),
                                v = (s2(ours) + s2(builtin)) / k,

with s2 the per-pixel sample variance over the k renders: ``v`` estimates
Var(d) per pixel without bias (noise is independent between pixels). Under
equality z is close to N(0, 1) (t-like: a block whose variance one pixel
dominates, e.g. at the edge of the light, has ~6 degrees of freedom), and a
firefly gives |z| ~ 1 because it enters ``v`` as well as ``d``. Accepted:
mean z^2 <= 1.4 and max |z| <= 6 over the ~470-580 block-channels. Bounds:
the mean of ~470 values of z^2 has a standard deviation of ~0.07, so 1.4
is ~ 5 sigma; P(|t_6| > 6) ~ 1e-3 for the few dominated blocks. Measured
under equality (ours vs ours, built-in vs built-in, ours vs built-in, with
several seed sets, and the seeds used here): mean z^2 0.96-1.21, max |z|
2.9-3.7; at 4 x 1024 spp the two cameras' image means differ by 0.03 %.

Sampler seeds are distinct 32-bit values drawn from a SeedSequence, as the
renderer's own pass seeds are (render.seeds). Each side renders k = 4
times 121 spp (11 x 11, a multijitter grid).

The test can fail: the same acceptance rejects our camera with fx 1 % off,
with cx moved by one pixel, and (thin lens) with the aperture a third smaller.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from render.engine.setup import start
from tests.helpers import ROOT, block_z, engine

WIDTH, HEIGHT = 64, 48
SPP = 121
#: independent renders per camera (the modified cameras of the failure checks: 2)
RENDERS = 4
BLOCK = 4
MAX_DEPTH = 8
SAMPLER = "multijitter"
#: acceptance bounds, derived in the module docstring
MAX_MEAN_Z2 = 1.4
MAX_ABS_Z = 6.0
SEEDS = [int(s) for s in np.random.SeedSequence(20240613).generate_state(3 * RENDERS)]
REF_SEEDS, OUR_SEEDS, CHANGED_SEEDS = SEEDS[:RENDERS], SEEDS[RENDERS:2 * RENDERS], SEEDS[2 * RENDERS:2 * RENDERS + 2]
CORNELL = "scenes/cornell_box.toml"
# thin lens: 50 mm f/1.4 focused at 1.5 m on a 18 mm wide sensor: blur of 1-3 px
# on the box (fx = s_i / pitch = 184 px)
F_M, F_NUMBER, FOCUS_M, SENSOR_WIDTH_MM = 0.050, 1.4, 1.5, 18.0


def pose():
    """World-to-camera R, t (OpenCV) of a camera at (0.1, 1, 3.2) looking into the box, slightly turned."""
    turn, _ = cv2.Rodrigues(np.array([0.05, -0.1, 0.02]))
    R = turn @ np.diag([1.0, -1.0, -1.0])  # camera x = world x, y = -world y, z = -world z, then turned
    centre = np.array([0.1, 1.0, 3.2])
    return R, -R @ centre, centre


def load(root, camera):
    R, t, _ = pose()
    raw = {"scene": {"file": str(root / CORNELL)},
           "camera": {"width": WIDTH, "height": HEIGHT, "R": R.tolist(), "t": t.tolist(), **camera},
           "render": {"spp": SPP, "max_depth": MAX_DEPTH, "sampler": SAMPLER}}
    return validate_frame(root / "equivalence.toml", raw)


def builtin_scene(loaded, sensor):
    """The same scene with a built-in Mitsuba sensor (``sensor``: type and lens keys)."""
    mi = start(loaded.cfg.render.variant, loaded.cfg.render.threads)
    from render.engine.scene_builder import build_dict

    R, _, centre = pose()
    d = build_dict(loaded.scene)
    d["sensor"] = {
        **sensor,
        "to_world": mi.ScalarTransform4f().look_at(origin=centre.tolist(), target=(centre + R[2]).tolist(), up=(-R[1]).tolist()),
        "film": {"type": "hdrfilm", "width": WIDTH, "height": HEIGHT, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        "sampler": {"type": SAMPLER, "sample_count": SPP},
    }
    d["integrator"] = {"type": "path", "max_depth": MAX_DEPTH}
    scene = mi.load_dict(d, optimize=False)
    return lambda seed: np.asarray(mi.render(scene, spp=SPP, seed=seed), np.float64)


def ours(renderer, cam=None):
    if cam is not None:
        renderer.set_camera(cam)
    return lambda seed: renderer.radiance([SPP], [seed]).astype(np.float64)


def fov_deg(fx):
    """Mitsuba's horizontal fov across the full film width for focal length fx (px)."""
    return math.degrees(2.0 * math.atan(WIDTH / 2.0 / fx))


def agrees(z) -> bool:
    return float(np.mean(z**2)) <= MAX_MEAN_Z2 and float(z.max()) <= MAX_ABS_Z


def summary(z) -> str:
    return f"mean z^2 {np.mean(z**2):.3f}, max |z| {z.max():.2f} over {z.size} block-channels"


@pytest.fixture(scope="module")
def pinhole():
    root = ROOT
    fx = 60.0
    loaded = load(root, {"model": "pinhole", "fx": fx})
    renderer = engine(loaded)
    render_builtin = builtin_scene(loaded, {"type": "perspective", "fov": fov_deg(fx), "fov_axis": "x"})
    ref = [render_builtin(s) for s in REF_SEEDS]
    return loaded, renderer, ref


@pytest.fixture(scope="module")
def thin_lens():
    root = ROOT
    loaded = load(root, {"model": "thin_lens", "sensor_width_mm": SENSOR_WIDTH_MM,
                         "lens": {"focal_length_mm": F_M * 1e3, "f_number": F_NUMBER, "focus_distance_m": FOCUS_M}})
    # the focused lens's magnification, textbook: s_i = f s_o / (s_o - f), fx = s_i / pitch
    fx = F_M * FOCUS_M / (FOCUS_M - F_M) / (SENSOR_WIDTH_MM * 1e-3 / WIDTH)
    assert loaded.camera.K[0, 0] == pytest.approx(fx, rel=1e-12)
    renderer = engine(loaded)
    render_builtin = builtin_scene(loaded, {"type": "thinlens", "fov": fov_deg(fx), "fov_axis": "x",
                                            "aperture_radius": F_M / F_NUMBER / 2.0, "focus_distance": FOCUS_M})
    ref = [render_builtin(s) for s in REF_SEEDS]
    return loaded, renderer, ref


def test_pinhole_equals_builtin_perspective(pinhole):
    loaded, renderer, ref = pinhole
    render = ours(renderer, loaded.camera)
    z = block_z([render(s) for s in OUR_SEEDS], ref, BLOCK)
    print(f"{summary(z)} (limits: mean z^2 <= {MAX_MEAN_Z2}, max |z| <= {MAX_ABS_Z})")
    assert agrees(z), summary(z)


def test_thin_lens_equals_builtin_thinlens(thin_lens):
    loaded, renderer, ref = thin_lens
    render = ours(renderer, loaded.camera)
    z = block_z([render(s) for s in OUR_SEEDS], ref, BLOCK)
    print(f"{summary(z)} (limits: mean z^2 <= {MAX_MEAN_Z2}, max |z| <= {MAX_ABS_Z})")
    assert agrees(z), summary(z)


def scaled_fx(cam, factor):
    K = cam.K.copy()
    K[0, 0] *= factor
    K[1, 1] *= factor
    return dataclasses.replace(cam, K=K)


def shifted_cx(cam, px):
    K = cam.K.copy()
    K[0, 2] += px
    return dataclasses.replace(cam, K=K)


@pytest.mark.parametrize("change", ["fx_1pct", "cx_1px"])
def test_pinhole_comparison_detects_small_errors(pinhole, change):
    """A 1 % zoom or a one-pixel shift is rejected by the same acceptance."""
    loaded, renderer, ref = pinhole
    cam = scaled_fx(loaded.camera, 1.01) if change == "fx_1pct" else shifted_cx(loaded.camera, 1.0)
    render = ours(renderer, cam)
    z = block_z([render(s) for s in CHANGED_SEEDS], ref, BLOCK)
    print(f"{change}: {summary(z)} (must exceed mean z^2 {MAX_MEAN_Z2} or max |z| {MAX_ABS_Z})")
    assert not agrees(z), summary(z)


@pytest.mark.parametrize("change", ["fx_1pct", "aperture_third_smaller"])
def test_thin_lens_comparison_detects_small_errors(thin_lens, change):
    """A 1 % zoom or an aperture a third too small (f-number x 1.5) is rejected.

    (At 64 x 48 the blur disks are 1-3 px, so smaller aperture errors hide
    in the noise: f-number x 1.25 gave mean z^2 1.7, x 1.1 gave 1.2.)
    """
    loaded, renderer, ref = thin_lens
    cam = loaded.camera
    cam = scaled_fx(cam, 1.01) if change == "fx_1pct" else dataclasses.replace(cam, f_number=cam.f_number * 1.5)
    render = ours(renderer, cam)
    z = block_z([render(s) for s in CHANGED_SEEDS], ref, BLOCK)
    print(f"{change}: {summary(z)} (must exceed mean z^2 {MAX_MEAN_Z2} or max |z| {MAX_ABS_Z})")
    assert not agrees(z), summary(z)
