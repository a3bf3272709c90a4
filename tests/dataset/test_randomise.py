"""Randomisers of [dataset.vary]: lights, the environment, materials.

Each randomiser's draws follow the frame seed (the same values in another
process and in any frame order), cover their configured distribution
(Kolmogorov-Smirnov and chi-square against the distribution itself, with
the critical values of the sample size at a 1e-3 false-alarm rate) and land
in the renderer: a frame rendered on a scene re-set from frame to frame
equals the same frame loaded afresh, a light's colour temperature gives the
Planckian chromaticity of Krystek's closed form on a white patch, and no
kernel is compiled after the first frame.
"""

from __future__ import annotations

import colorsys
import json
import math
import subprocess
import sys

import drjit as dr
import numpy as np
import pytest

from render.dataset import worker
from render.dataset.plan import plan_dataset
from render.dataset.worker import frame_job
from render.errors import ConfigError
from render.seeds import FrameSeeds
from tests.dataset.randomise_scene import write_dataset
from tests.helpers import ROOT, engine, read_exr, write

#: draws per distribution test: KS's critical distance at alpha = 1e-3 is then sqrt(ln(2/alpha) / 2n) = 0.039
DRAWS = 2500
ALPHA = 1e-3


def ks_bound(n: int) -> float:
    """The two-sided Kolmogorov-Smirnov critical distance for ``n`` samples at ``ALPHA`` (asymptotic, Smirnov's)."""
    return math.sqrt(math.log(2 / ALPHA) / (2 * n))


def ks_uniform(x, lo, hi) -> float:
    """Largest distance between the empirical CDF of ``x`` and the uniform CDF on ``[lo, hi]``."""
    x = np.sort((np.asarray(x, float) - lo) / (hi - lo))
    n = len(x)
    return float(max(np.max(np.arange(1, n + 1) / n - x), np.max(x - np.arange(n) / n)))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("randomise")


@pytest.fixture(scope="module")
def plan(folder):
    return plan_dataset(write_dataset(folder / "set", frames=4, seed=1))  # frame 3 swaps in the other envmap and texture


@pytest.fixture(scope="module")
def draws(folder):
    """The sampled values of DRAWS frames (drawn as a plan draws them; the frames are not validated one by one)."""
    from render.dataset import sampling

    few = plan_dataset(write_dataset(folder / "many", frames=2))
    return [sampling.frame_values(few.dataset, few.seed, i) for i in range(DRAWS)]


def test_draws_follow_the_seed_in_another_process(plan):
    here = [plan.values(i) for i in (3, 0, 2)]
    code = ("import json, sys; from render.dataset.plan import plan_dataset; p = plan_dataset(sys.argv[1]); "
            "print(json.dumps([p.values(i) for i in (3, 0, 2)]))")
    out = subprocess.run([sys.executable, "-c", code, str(plan.path)], capture_output=True, text=True, check=True, cwd=ROOT)
    assert json.loads(out.stdout) == json.loads(json.dumps(here))
    # another seed draws other values (the comparison above can fail)
    other = plan_dataset(write_dataset(plan.path.parent.parent / "seed4", frames=4, seed=4))
    assert other.values(3)["scene.lights.key.temperature_k"] != here[0]["scene.lights.key.temperature_k"]


def test_sphere_cap_is_uniform_in_area(draws):
    p = np.array([d["scene.lights.key.position"] for d in draws])
    r = np.linalg.norm(p, axis=1)
    cos_polar = p[:, 1] / r
    azimuth = np.arctan2(p[:, 2], p[:, 0])
    bound = ks_bound(DRAWS)
    assert ks_uniform(r, 2.5, 3.5) < bound
    assert ks_uniform(cos_polar, math.cos(math.radians(60.0)), 1.0) < bound  # equal areas <=> cos(polar) uniform
    assert ks_uniform(azimuth, -math.pi, math.pi) < bound
    assert ks_uniform(np.degrees(np.arccos(cos_polar)), 0.0, 60.0) > bound  # negative control: the polar angle is not uniform
    spot = np.array([d["scene.lights.spot.position"] for d in draws])
    np.testing.assert_allclose(np.linalg.norm(spot, axis=1), 3.0, rtol=1e-12)
    assert np.degrees(np.arccos(spot[:, 1] / 3.0)).max() <= 45.0


def test_scalar_draws_cover_their_range(draws):
    bound = ks_bound(DRAWS)
    assert ks_uniform([d["scene.lights.key.temperature_k"] for d in draws], 2500.0, 8000.0) < bound
    assert ks_uniform([d["scene.objects.metal.material.roughness"] for d in draws], 0.05, 0.6) < bound
    assert ks_uniform([d["scene.objects.vase.material.metallic"] for d in draws], 0.0, 1.0) < bound
    assert ks_uniform([d["scene.objects.vase.material.roughness"] for d in draws], 0.1, 0.9) < bound
    assert ks_uniform([d["scene.environment.rotation_deg"] for d in draws], 0.0, 360.0) < bound
    assert ks_uniform(np.log([d["scene.environment.scale"] for d in draws]), math.log(0.5), math.log(2.0)) < bound
    intensity = np.array([d["scene.lights.key.intensity"] for d in draws])
    for channel in intensity.T:
        assert ks_uniform(channel, 5.0, 20.0) < bound


def test_hsv_colours_cover_their_ranges(draws):
    hsv = np.array([colorsys.rgb_to_hsv(*d["scene.objects.ball.material.color"]) for d in draws])
    bound = ks_bound(DRAWS)
    assert ks_uniform(hsv[:, 0] * 360.0, 0.0, 360.0) < bound
    assert ks_uniform(hsv[:, 1], 0.5, 1.0) < bound
    assert ks_uniform(hsv[:, 2], 0.3, 0.9) < bound


def test_file_choices_are_equally_likely(draws, folder):
    from scipy.stats import chi2

    for key, names in (("scene.environment.file", ("a.exr", "b.exr")), ("scene.objects.poster.material.color.file", ("a.png", "b.png"))):
        picked = [d[key] for d in draws]
        assert {p.rsplit("/", 1)[-1] for p in picked} == set(names)
        counts = np.array([sum(p.endswith("/" + n) for p in picked) for n in names])
        statistic = float(((counts - DRAWS / 2) ** 2 / (DRAWS / 2)).sum())
        assert statistic < chi2.ppf(1 - ALPHA, len(names) - 1), counts


def test_light_subsets_are_equally_likely(draws):
    """``subset = { of = ["key", "spot"], count = [1, 2] }``: k uniform on 1..2, then every k-subset alike: 1/4, 1/4, 1/2."""
    from scipy.stats import chi2

    seen = [tuple(d["scene.lights_on"]) for d in draws]
    outcomes = {("key",): 0.25, ("spot",): 0.25, ("key", "spot"): 0.5}
    assert set(seen) == set(outcomes)
    counts = np.array([seen.count(o) for o in outcomes])
    expected = DRAWS * np.array(list(outcomes.values()))
    assert float(((counts - expected) ** 2 / expected).sum()) < chi2.ppf(1 - ALPHA, len(outcomes) - 1), counts


def _frame_radiance(out, index):
    exr = read_exr(out / "frames" / f"{index:06d}.exr")
    return np.stack([exr["R"], exr["G"], exr["B"]], axis=-1)


def test_a_reset_scene_renders_what_a_fresh_load_renders(plan, folder):
    """Every randomised light, envmap and material reaches the renderer: the dataset's frame equals a fresh load of it."""
    out = folder / "fresh"
    worker._state = None
    images = {}
    for index in (2, 0, 3, 1):  # out of order: each frame re-sets a scene last set for another one
        frame_job(plan, index, out)
        images[index] = _frame_radiance(out, index)
    used = {plan.values(i)["scene.environment.file"] for i in range(4)} | {plan.values(i)["scene.objects.poster.material.color.file"] for i in range(4)}
    assert len(used) == 4, used  # both envmaps and both textures are swapped in
    for index in (3, 0):
        _, loaded = plan.frame(index)
        fresh = engine(loaded)
        counts = fresh.pass_counts(loaded.cfg.render.spp)
        ref = fresh.radiance(counts, FrameSeeds(plan.seed, index).mitsuba(len(counts)))
        # the same scene, the same samples: equal to float32 rounding. Values updated in place reach float32 by
        # another path than a load's (a float64 matrix rounded once against Mitsuba's float32 chain; the principled
        # BSDF's derived terms): measured, a transform's few ulps carry to 2e-5 at a pixel's edge, and up to 15 of the
        # 9216 values (0.16 %) on the principled vase differ by up to 5.5e-4, so: 99 % within 1e-4, all within 1e-3
        rel = np.abs(images[index] - ref) / np.maximum(np.abs(ref), 1e-2)
        assert np.mean(rel > 1e-4) < 1e-2 and rel.max() < 1e-3, (index, np.mean(rel > 1e-4), rel.max())
        other = 1 if index == 0 else 2
        assert np.abs(images[other] - ref).max() > 1e-2  # negative control: another frame's randomisation is visible


def test_no_kernel_after_the_first_frame(folder):
    plan = plan_dataset(write_dataset(folder / "kernels", frames=4, seed=1))
    assert plan.varying_lights == (0, 1, 2) and set(plan.varying_objects) == {2, 3, 4, 5}
    worker._state = None
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        frame_job(plan, 0, folder / "kernels" / "out")
        dr.kernel_history()  # reading the history clears it
        for index in range(1, 4):
            frame_job(plan, index, folder / "kernels" / "out")
            kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            assert len(kernels) >= 3
            fresh = [k for k in kernels if not k["cache_hit"] or k["cache_disk"]]
            assert not fresh, (index, fresh)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    values = [plan.values(i) for i in range(1, 4)]
    assert len({v["scene.environment.file"] for v in values}) == 2 and len({v["scene.objects.poster.material.color.file"] for v in values}) == 2


WHITE = """
[[objects]]
name = "card"
shape = "rectangle"
size = [2.0, 2.0]
material = {{ type = "diffuse", color = [0.8, 0.8, 0.8] }}
[[lights]]
name = "lamp"
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = [2.0, 2.0, 2.0]
"""


def test_colour_temperature_gives_the_planckian_chromaticity(folder):
    import colour

    root = folder / "white"
    write(root / "white.toml", WHITE.format())
    config = write(root / "dataset.toml", """
        seed = 2
        [scene]
        file = "white.toml"
        [camera]
        width = 16
        height = 12
        fov_deg = 30.0
        position = [0.0, 0.0, 3.0]
        look_at = [0.0, 0.0, 0.0]
        [render]
        spp = 1
        max_depth = 2
        threads = 1
        [dataset.sweep]
        "scene.lights.lamp.temperature_k" = [2700.0, 4500.0, 10000.0]
        """)
    plan = plan_dataset(config)
    worker._state = None
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    luminances, seen = [], set()
    for index in range(3):
        record = frame_job(plan, index, root / "out")
        temperature = record["sampled"]["scene.lights.lamp.temperature_k"]
        seen.add(temperature)
        patch = _frame_radiance(root / "out", index)[4:8, 6:10].reshape(-1, 3).astype(np.float64)
        xyz = colour.RGB_to_XYZ(patch.mean(axis=0), srgb, illuminant=None, chromatic_adaptation_transform=None)
        xy = colour.XYZ_to_xy(xyz)
        # Krystek's rational fit of the Planckian locus (CIE 1960 uv) is within 1e-4 of Planck's law over 1000-15000 K;
        # the render is float32 (1e-7): 1e-3 leaves room for neither more than an order of magnitude
        reference = colour.UCS_uv_to_xy(colour.temperature.CCT_to_uv_Krystek1985(temperature))
        np.testing.assert_allclose(xy, reference, atol=1e-3)
        luminances.append(xyz[1])
    assert len(seen) == 3
    # the luminance is the configured one whatever the temperature (a directional light: every sample sees the
    # same irradiance): equal to float32 rounding (colour-science's sRGB Y row is the BT.709 weights the light is
    # scaled with, 0.2126, 0.7152, 0.0722)
    np.testing.assert_allclose(luminances, luminances[0], rtol=1e-5)


@pytest.mark.parametrize("key, value, message", [
    ("scene.lights.sky.temperature_k", "{ uniform = [3000.0, 5000.0] }", ["scene.lights.sky.temperature_k: colours a point, spot, directional or constant light"]),
    ("scene.lights.nope.position", "{ uniform = [[0.0, 1.0, 0.0], [1.0, 2.0, 1.0]] }", ["scene.lights.nope: no light of that name"]),
    ("scene.lights.spot.cutoff_deg", "{ uniform = [10.0, 30.0] }", ["scene.lights.spot.cutoff_de", "(a spot light can change intensity, look_at, on, position"]),
    ("scene.lights.sky.file", '{ files = "nothing/*.exr" }', ["dataset.vary.\"scene.lights.sky.file\".files: 'nothing/*.exr' matches no file"]),
    ("scene.lights.sky.on", "{ choice = [false] }", ["switches a point, spot, directional or constant light off, not a envmap light"]),
    ("scene.lights_off", '{ choice = [["key"]] }', ["scene.lights_off: unknown key"]),
])
def test_bad_randomiser_keys_are_refused(folder, key, value, message):
    root = folder / f"bad_{key.replace('.', '_')}"
    config = write_dataset(root, frames=2, extra=f'"{key}" = {value}')
    with pytest.raises(ConfigError) as e:
        plan_dataset(config)
    assert any(line.startswith(f"{config}: ") and all(m in line for m in message) for line in e.value.lines), e.value.lines


def test_a_sunsky_scale_is_refused_and_its_sun_varies(folder):
    scene = """
        [[objects]]
        name = "ground"
        shape = "rectangle"
        size = [4.0, 4.0]
        rotation_deg = [-90.0, 0.0, 0.0]
        [[lights]]
        name = "sun"
        type = "sunsky"
        sun_direction = [0.0, 1.0, 1.0]
        """
    for key, value, ok in (("scene.environment.sun_direction", "{ sphere_cap = { polar_max_deg = 70.0 } }", True),
                           ("scene.environment.turbidity", "{ uniform = [2.0, 6.0] }", True),
                           ("scene.environment.sun_scale", "{ uniform = [0.5, 2.0] }", False)):
        root = folder / f"sun_{key.rsplit('.', 1)[-1]}"
        write(root / "sky.toml", scene)
        config = write(root / "d.toml", f"""
            [scene]
            file = "sky.toml"
            [camera]
            width = 16
            height = 12
            fov_deg = 60.0
            position = [0.0, 1.0, 3.0]
            look_at = [0.0, 0.0, 0.0]
            [dataset]
            frames = 3
            [dataset.vary]
            "{key}" = {value}
            """)
        if ok:
            plan = plan_dataset(config)
            assert plan.varying_lights == (0,)
            if key.endswith("sun_direction"):
                d = np.array([plan.values(i)[key] for i in range(3)])
                assert np.all(np.degrees(np.arccos(d[:, 1])) <= 70.0)
        else:
            with pytest.raises(ConfigError) as e:
                plan_dataset(config)
            assert "scene.lights.sun.sun_scale: frame 1 (scene.environment.sun_scale = " in e.value.lines[0]
            assert "cannot change between frames without reloading the scene" in e.value.lines[0]
