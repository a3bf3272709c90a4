"""The ``opencv_camera`` plugin (render.engine.camera): a new camera is data, not a new kernel.

The module's promise: every number a frame may change (pose, intrinsics,
distortion, lens, exposure, line time) is a ``dr.opaque`` value, so
:meth:`OpenCVCamera.configure` with another camera of the same structure
renders with the kernels already compiled. Checked with Dr.Jit's kernel
history (the reference for "compiled or not"), and the result checked
against an engine loaded afresh with the new camera: ground truth equal
(the same float32 ray arithmetic, so to the bit but for a rare outline
pixel) and radiance equal within float32 rounding of the accumulation.
The rays themselves are checked one by one in test_camera_rays.py.
"""

from __future__ import annotations

import dataclasses

import cv2
import drjit as dr
import numpy as np

from render.config import validate_frame
from render.seeds import FrameSeeds
from tests.helpers import ROOT, engine

SCENE = """
[[objects]]
shape = "rectangle"
size = [3.0, 3.0]
position = [0.0, 0.0, 4.0]
rotation_deg = [180.0, 0.0, 0.0]
material = { type = "diffuse", color = [0.6, 0.5, 0.4] }

[[objects]]
shape = "sphere"
radius = 0.4
position = [0.3, -0.2, 2.5]
material = { type = "diffuse", color = [0.2, 0.7, 0.3] }

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""
SPP = 4


def jit_kernels(fn):
    """(result, JIT kernels launched) of ``fn()``."""
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        dr.kernel_history_clear()
        out = fn()
        return out, [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]


def test_another_camera_renders_with_the_same_kernels_and_as_a_fresh_load(tmp_path):
    (tmp_path / "scene.toml").write_text(SCENE)
    raw = {"scene": {"file": str(tmp_path / "scene.toml")},
           "camera": {"model": "thin_lens", "width": 64, "height": 48, "fx": 60.0, "fy": 58.0, "cx": 31.0, "cy": 24.0,
                      "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0],
                      "lens": {"focal_length_mm": 20.0, "f_number": 4.0, "focus_distance_m": 2.5},
                      "distortion": {"k1": -0.05, "p1": 0.001}},
           "render": {"spp": SPP, "max_depth": 2}}
    loaded = validate_frame(ROOT / "tests" / "engine" / "camera.toml", raw)
    live = engine(loaded)
    from render.engine import camera as plugin  # a mi.Sensor subclass: importable once the engine set the variant

    assert isinstance(live.sensor, plugin.OpenCVCamera) and plugin.PLUGIN == "opencv_camera"
    seeds = FrameSeeds(2).mitsuba(1)
    _, first = jit_kernels(lambda: live.radiance(live.pass_counts(SPP), seeds))

    cam = loaded.camera
    R2 = cv2.Rodrigues(np.array([0.05, -0.08, 0.03]))[0] @ cam.R
    K2 = np.array([[66.0, 1.5, 33.2], [0.0, 61.0, 22.1], [0.0, 0.0, 1.0]])
    other = dataclasses.replace(cam, K=K2, R=R2, t=np.array([0.1, -0.05, 0.2]), dist=np.array([-0.1, 0.02, 0.0, 0.002, 0.0, 0.0, 0.0, 0.0]),
                                f_number=2.0, focus_distance_m=3.0)
    live.set_camera(other)
    img, second = jit_kernels(lambda: live.radiance(live.pass_counts(SPP), seeds))
    print(f"first camera: {len(first)} kernel launches, {sum(not k['cache_hit'] for k in first)} compiled; "
          f"after set_camera: {len(second)} launches, {sum(not k['cache_hit'] for k in second)} compiled (limit 0)")
    assert second and all(k["cache_hit"] for k in second)
    assert {k["hash"] for k in second} <= {k["hash"] for k in first}

    fresh = engine(loaded.with_camera(other))
    ref = fresh.radiance(fresh.pass_counts(SPP), seeds)
    a, b = live.ground_truth(), fresh.ground_truth()
    assert np.mean(a["id"] != b["id"]) < 2e-3
    same = (a["id"] == b["id"]) & np.isfinite(b["Z"])
    np.testing.assert_allclose(a["Z"][same], b["Z"][same], rtol=1e-6)
    rel = np.abs(img - ref).max() / ref.max()
    print(f"radiance after set_camera vs a fresh load: largest difference {rel:.1e} of the peak (limit 1e-5)")
    assert rel < 1e-5
    # the new camera is really in use: the first one's picture differs from it
    live.set_camera(cam)
    assert np.abs(live.radiance(live.pass_counts(SPP), seeds) - ref).max() > 0.05
