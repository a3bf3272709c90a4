"""Steady-state dataset frames never compile a kernel, and re-posed objects are where a fresh load puts them.

A Cornell-box dataset varies, per frame, the camera pose (orbit), the thin
lens (f-number, focus distance), distortion, a sphere's position (a shape
with ``to_world``), the tall box's rotation (a mesh: its vertices are
re-posed), the ceiling light's radiance, the floor's colour and the sensor's
exposure and read noise. Dr.Jit's kernel history (``JitFlag.KernelHistory``)
lists every kernel launched: after the first frame, every frame's kernels
must be found in the in-memory kernel cache (``cache_hit`` and not
``cache_disk``), i.e. nothing is compiled or loaded anew. A negative control
(a new image size) shows that the history does report a new kernel.

The ground truth of each dataset frame (on one scene re-posed frame after
frame) must match a Renderer loaded directly from that frame's config: the
same instance ids everywhere except pixels whose centre lies within float32
rounding of an edge, and Z, normals within float32 precision.
"""

from __future__ import annotations

import drjit as dr
import numpy as np
import pytest

from render.dataset.plan import plan_dataset
from render.dataset.worker import frame_job
from tests.helpers import ROOT, engine, write

FRAMES = 5


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("kernels")
    config = write(tmp / "kernels.toml", f"""
        seed = 1
        [scene]
        file = "{ROOT / 'scenes' / 'cornell_box.toml'}"
        [camera]
        model = "thin_lens"
        width = 64
        height = 48
        focal_length_mm = 35.0
        up = [0.0, 1.0, 0.0]
        [camera.lens]
        f_number = 4.0
        focus_distance_m = 3.0
        [render]
        spp = 4
        max_depth = 3
        threads = 1
        [sensor]
        pixel_pitch_um = 562.5  # a 36 mm wide sensor of 64 pixels
        exposure_s = 0.01
        [dataset]
        frames = {FRAMES}
        [dataset.vary]
        "camera.position" = {{ orbit = {{ target = [0.0, 1.0, 0.0], radius = [3.2, 3.8], azimuth_deg = [-25.0, 25.0], elevation_deg = [-5.0, 15.0] }} }}
        "camera.lens.f_number" = {{ log_uniform = [2.0, 11.0] }}
        "camera.lens.focus_distance_m" = {{ uniform = [2.5, 4.0] }}
        "camera.distortion.k1" = {{ uniform = [-0.1, 0.05] }}
        "scene.objects.front_sphere.position" = {{ uniform = [[0.1, 0.25, 0.2], [0.5, 0.25, 0.6]] }}
        "scene.objects.tall_box.rotation_deg" = {{ uniform = [[0.0, -30.0, 0.0], [0.0, 40.0, 0.0]] }}
        "scene.objects.light.emitter.radiance" = {{ uniform = [[8.0, 6.0, 2.0], [20.0, 14.0, 5.0]] }}
        "scene.objects.floor.material" = {{ choice = [{{ type = "diffuse", color = [0.7, 0.7, 0.7] }}, {{ type = "diffuse", color = [0.3, 0.5, 0.8] }}] }}
        "sensor.exposure_s" = {{ log_uniform = [0.005, 0.02] }}
        "sensor.read_noise_e" = {{ uniform = [1.0, 5.0] }}
        """)
    return plan_dataset(config), tmp / "out"


def jit_kernels():
    return [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]


def test_steady_state_frames_never_recompile(plan):
    plan, out = plan
    assert plan.kernels[0].distorted and set(plan.varying_objects) == {1, 6, 7, 8}  # floor, light, tall box, front sphere
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        frame_job(plan, 0, out)
        jit_kernels()  # reading the history clears it
        for index in range(1, FRAMES):
            frame_job(plan, index, out)
            kernels = jit_kernels()
            assert len(kernels) >= 3  # beauty, ground truth, ... were launched and recorded
            fresh = [k for k in kernels if not k["cache_hit"] or k["cache_disk"]]
            assert not fresh, (index, fresh)
        # negative control: another image size is another kernel, and the history says so
        _, loaded = plan.frame(0)
        loaded.cfg.camera.width = loaded.camera.width = 65
        engine(loaded, distorted=True).radiance([4], [0])
        assert any(not k["cache_hit"] or k["cache_disk"] for k in jit_kernels())
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


def test_reposed_objects_match_a_fresh_load(plan):
    plan, out = plan
    from render.dataset import worker

    masks = []
    for index in (3, 1, 4):  # out of order: each frame re-poses a scene last posed for another frame
        frame_job(plan, index, out)
        gt = worker._state.pipelines[0].engine.ground_truth()
        _, loaded = plan.frame(index)
        fresh = engine(loaded, distorted=True)
        ref = fresh.ground_truth()
        same = gt["id"] == ref["id"]
        # a differing id needs a pixel centre within float32 rounding of an object's edge
        assert same.mean() > 0.998, (index, same.mean())
        both = same & np.isfinite(ref["Z"])
        np.testing.assert_allclose(gt["Z"][both], ref["Z"][both], rtol=1e-5)
        np.testing.assert_allclose(gt["normal"][both], ref["normal"][both], atol=1e-4)
        masks.append(gt["id"])
    # the tall box (id 7) and the front sphere (id 8) really move between these frames
    for iid in (7, 8):
        assert (masks[0] == iid).sum() != (masks[1] == iid).sum() or np.any((masks[0] == iid) != (masks[1] == iid))
