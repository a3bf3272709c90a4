"""The ghost pass in the render kernel: a point light 5 deg off the axis through the uncoated double Gauss at f/8.

Each of the brightest ghosts is rendered alone (one surface pair at a
time) and its centroid and energy compared with the test's own paraxial
ABCD analysis and Fresnel closed forms (``tests/camera/lens/ghost_ref.py``,
acceptance of issue 27: 2 px, 10 %). Ghosts off must leave the compiled
kernel as it was, and a frame with ghosts on is the frame without plus the pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from render.api import load_config, render_frame
from render.engine.kernel import KernelSpec
from render.errors import ConfigError
from render.frame import FramePipeline
from render.seeds import FrameSeeds
from tests.camera.lens import ghost_ref as ref
from tests.camera.lens.test_ghosts import brightest
from tests.helpers import ROOT

W, H, SENSOR_MM = 96, 64, 36.0
PITCH_MM = SENSOR_MM / W
FIELD_DEG, DISTANCE_M, INTENSITY = 5.0, 1.0e4, 1.0e8


def config(folder, ghosts=True, **lens):
    """A point light alone, 5 deg above the axis of a lens camera (the double Gauss at f/8 unless ``lens`` says)."""
    scene = folder / "light.toml"
    t = math.radians(FIELD_DEG)
    # world +y up, the camera looks along +z: a light at +y is above the axis (camera y is down)
    scene.write_text(f'[[lights]]\ntype = "point"\nposition = [0.0, {DISTANCE_M * math.sin(t)!r}, {DISTANCE_M * math.cos(t)!r}]\n'
                     f'intensity = [{INTENSITY}, {INTENSITY}, {INTENSITY}]\n')
    table = {"prescription": str(ROOT / "lenses" / "double_gauss_50mm.zmx"), "f_number": 8.0, "focus_distance_m": DISTANCE_M, **lens}
    if ghosts is not None:
        table["ghosts"] = ghosts
    return {"name": "ghosts", "scene": {"file": str(scene)},
            "camera": {"model": "lens", "width": W, "height": H, "sensor_width_mm": SENSOR_MM, "position": [0.0, 0.0, 0.0],
                       "look_at": [0.0, 0.0, 1.0], "lens": table},
            "render": {"spp": 1}}


@pytest.fixture(scope="module")
def engine(tmp_path_factory):
    loaded = load_config(config(tmp_path_factory.mktemp("ghosts")))
    engine = FramePipeline(loaded).engine
    engine.set_camera(loaded.camera)
    return loaded, engine


def lens_light(camera):
    """The light in lens coordinates (mm): camera frame X_c = R X_w + t (OpenCV), then (x, -y, z_EP - z) (docs/lenses.md)."""
    t = math.radians(FIELD_DEG)
    c = camera.R @ np.array([0.0, DISTANCE_M * math.sin(t), DISTANCE_M * math.cos(t)]) + camera.t.ravel()
    return c[0] * 1e3, -c[1] * 1e3, camera.lens_system.entrance_pupil_z_mm - c[2] * 1e3


def test_each_bright_ghost_where_and_as_bright_as_the_paraxial_analysis_says(engine):
    loaded, eng = engine
    cam = loaded.camera
    system = cam.lens_system
    light = lens_light(cam)
    pairs = brightest(system, light)
    for pair in [None, *pairs]:
        img = eng.ghosts(np.random.default_rng(1), pairs=[] if pair is None else [pair], direct=pair is None, rays=1 << 16)
        g = img[..., 1].astype(np.float64)
        (cx, cy), _, omega, radius = ref.ghost_footprint(system.prescription, pair, system.sensor_z_mm, light)
        # the ghost must lie inside the image for its sum to be its energy
        assert radius + max(abs(cx), abs(cy)) < SENSOR_MM * H / W / 2, pair
        v, u = np.mgrid[0:H, 0:W]
        # sensor point (x, y) in lens coordinates is pixel (cx - x / p, cy + y / p) (the lens inverts, the read-out turns it upright)
        u_ref, v_ref = (W - 1) / 2 - cx / PITCH_MM, (H - 1) / 2 + cy / PITCH_MM
        assert abs((g * u).sum() / g.sum() - u_ref) < 2.0, pair  # issue 27: within 2 px
        assert abs((g * v).sum() / g.sum() - v_ref) < 2.0, pair
        # a pixel's value is the irradiance over its area in units of radiance_scale (W m^-2 per W m^-2 sr^-1)
        power_w = g.sum() * (PITCH_MM * 1e-3) ** 2 / system.radiance_scale
        assert power_w == pytest.approx(INTENSITY * omega * ref.fresnel_factor(system.prescription, pair), rel=0.10), pair


def test_ghosts_off_compile_the_same_kernel(tmp_path):
    """The ghost pass is a kernel of its own: with ghosts on, off or unsaid the frame's kernel spec is the same,
    and a frame with ghosts off launches exactly the kernels (by Dr.Jit's hashes) of one without the key."""
    import drjit as dr

    specs = [KernelSpec.of(load_config(config(tmp_path, ghosts=g))) for g in (None, False, True)]
    assert specs[0] == specs[1] == specs[2]
    hashes = []
    for ghosts in (None, False):
        loaded = load_config(config(tmp_path, ghosts=ghosts))
        dr.kernel_history_clear()
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
            render_frame(loaded)
            history = dr.kernel_history()
        hashes.append(sorted(str(k["hash"]) for k in history if k.get("type") == dr.KernelType.JIT))
    assert hashes[0] and hashes[0] == hashes[1]


#: a biconvex singlet behind its stop (ISETCam .json): one ghost pair, so the frame test compiles two small kernels, not 37
SINGLET = ('{"name": "singlet", "description": "a test singlet", "surfaces": ['
           '{"radius": 0, "thickness": 2.0, "ior": 0, "semi_aperture": 5.0}, '
           '{"radius": 50.0, "thickness": 4.0, "ior": 1.5, "semi_aperture": 8.0}, '
           '{"radius": -50.0, "thickness": 0.0, "ior": 1, "semi_aperture": 8.0}]}')


def test_a_frame_with_ghosts_is_the_frame_without_plus_the_pass(tmp_path):
    (tmp_path / "singlet.json").write_text(SINGLET)
    lens = {"prescription": str(tmp_path / "singlet.json")}
    on = load_config(config(tmp_path, ghosts=True, ghost_rays=4096, **lens))
    frame = render_frame(on)
    with_ghosts = frame.radiance
    record = frame.metadata["render"]["ghosts"]
    assert record["rays_per_path"] == 4096 and record["lights"] == 1
    without = render_frame(load_config(config(tmp_path, ghosts=False, **lens))).radiance
    eng = FramePipeline(on).engine
    eng.set_camera(on.camera)
    ghosts = eng.ghosts(FrameSeeds(0).ghost_rng())
    assert ghosts.sum() > 0 and without.sum() == 0  # a camera ray never hits a point light: all its light is the pass's
    np.testing.assert_allclose(with_ghosts, without + ghosts, rtol=1e-6, atol=0)
    # the point light's own image: at the pixel of its chief ray, far brighter than any ghost
    t = math.radians(FIELD_DEG)
    u, v = on.camera.project(np.array([[0.0, DISTANCE_M * math.sin(t), DISTANCE_M * math.cos(t)]]))[0]
    peak = np.unravel_index(with_ghosts[..., 1].argmax(), (H, W))
    assert abs(peak[0] - v) <= 1 and abs(peak[1] - u) <= 1


@pytest.mark.parametrize("lens, variant, message", [
    ({"fresnel": False}, "llvm_ad_rgb", "needs Fresnel reflection"),
    ({}, "llvm_ad_spectral", "RGB variants only"),
])
def test_refusals(tmp_path, lens, variant, message):
    raw = config(tmp_path, **lens)
    raw["render"]["variant"] = variant
    with pytest.raises(ConfigError, match=f"camera.lens.ghosts: .*{message}"):
        load_config(raw)


def test_ghost_rays_without_ghosts_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="camera.lens.ghost_rays: has no effect without camera.lens.ghosts = true"):
        load_config(config(tmp_path, ghosts=False, ghost_rays=100))


def test_the_pass_takes_the_lights_intensity_as_set_for_the_frame(engine):
    """A sequence sets a light's intensity per frame (Engine.set_emission): the pass follows it, channel by channel."""
    loaded, eng = engine
    before = eng.ghosts(np.random.default_rng(2), pairs=[], rays=1 << 12)
    eng.set_emission({}, {0: [INTENSITY, 2 * INTENSITY, 0.5 * INTENSITY]})
    try:
        (_, rgb), = eng.ghost_lights()
        after = eng.ghosts(np.random.default_rng(2), pairs=[], rays=1 << 12)
    finally:
        eng.set_emission({}, {0: [INTENSITY] * 3})
    # Mitsuba's float32 intensity
    np.testing.assert_allclose(rgb, [INTENSITY, 2 * INTENSITY, 0.5 * INTENSITY], rtol=1e-6)
    # the same rays (same seed), the weights times the new intensity: float32 sums
    np.testing.assert_allclose(after.sum(axis=(0, 1)) / before.sum(axis=(0, 1)), [1.0, 2.0, 0.5], rtol=1e-5)


def test_spot_lights_shine_on_the_lens_with_their_fall_off(tmp_path):
    """Any light at a point makes ghosts: a spot light's intensity towards the lens is Mitsuba's own (its beam's fall-off);
    one that points away is left out."""
    from render.engine.ghosts import point_lights

    scene = tmp_path / "spots.toml"
    scene.write_text('[[lights]]\ntype = "spot"\nposition = [0.0, 0.0, 50.0]\nlook_at = [0.0, 0.0, 0.0]\nintensity = [7.0, 7.0, 7.0]\n'
                     'cutoff_deg = 10.0\nbeam_width_deg = 5.0\n'
                     '[[lights]]\ntype = "spot"\nposition = [1.0, 0.0, 50.0]\nlook_at = [1.0, 0.0, 100.0]\nintensity = [7.0, 7.0, 7.0]\n')
    raw = config(tmp_path)
    raw["scene"]["file"] = str(scene)
    loaded = load_config(raw)
    eng = FramePipeline(loaded).engine
    eng.set_camera(loaded.camera)
    lights = point_lights(eng.scene, np.zeros(3))
    assert len(lights) == 1  # the second points away from the lens: nothing towards it
    position, rgb = lights[0]
    np.testing.assert_allclose(position, [0.0, 0.0, 50.0], atol=1e-5)
    np.testing.assert_allclose(rgb, 7.0, rtol=1e-5)  # the lens is on the beam's axis: inside beam_width, the full intensity


def test_the_same_seed_gives_the_same_image_bit_for_bit(engine):
    """The pass sums its rays on the host in a fixed order: no dependence on how the kernel's threads interleave."""
    _, eng = engine
    images = [eng.ghosts(np.random.default_rng(5), pairs=[(0, 6), (8, 10)], rays=1 << 14) for _ in range(2)]
    assert images[0].sum() > 0 and np.array_equal(images[0], images[1])
