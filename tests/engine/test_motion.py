"""Moving objects: time slices reuse one kernel, slice count, ground truth, config.

The scene is the emissive half-plane of :mod:`tests.test_rolling_shutter`
moving sideways at ``v`` in front of a still camera: every point of it is at
depth ``d``, so its image moves at exactly ``fx v / d`` px/s (textbook
pinhole projection), the number the automatic slice count must use.
"""

from __future__ import annotations

import json
import math

import drjit as dr
import numpy as np
import pytest

from render import cli
from render.config import validate_frame
from render.engine.slices import SLICE_MOTION_PX
from tests.engine.test_rolling_shutter import CX, DEPTH_M, FX, HEIGHT, LINE_TIME_S, SPEED_MPS, SPP, half_plane_scene, render, renderer
from tests.helpers import engine, write

EXPOSURE_S = 1e-4
EDGE_X = -0.17


def moving_edge(tmp_path, **kw):
    return renderer(tmp_path, half_plane_scene(EDGE_X, "rectangle", (SPEED_MPS, 0.0, 0.0)),
                    line_time_s=LINE_TIME_S, exposure_s=EXPOSURE_S, **kw)


def jit_launches(fn) -> list[dict]:
    """The JIT kernels (not memsets or reductions) that ``fn()`` launches, in order."""
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # reading the history clears it
    try:
        fn()
        return [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


def test_time_slices_reuse_the_compiled_kernel(tmp_path):
    r = moving_edge(tmp_path, render_extra={"time_slices": 4})
    few = jit_launches(lambda: render(r))
    r.time_slices = 8
    r.set_camera(r.camera, EXPOSURE_S, LINE_TIME_S)
    many = jit_launches(lambda: render(r))
    assert r.slice_plan.count == 8

    def megakernel(launches):
        return [k for k in launches if k["operation_count"] == max(x["operation_count"] for x in launches)]

    # the path tracer ran once per slice (one pass each), always the same kernel
    assert len(megakernel(few)) == 4 and len(megakernel(many)) == 8
    assert len({k["hash"] for k in megakernel(few) + megakernel(many)}) == 1
    # within the first frame each kernel compiles at most once: repeats are cache hits
    seen = set()
    for k in few:
        if k["hash"] in seen:
            assert k["cache_hit"], "a slice recompiled a kernel"
        seen.add(k["hash"])
    # twice the slices need no kernel the first frame did not have, and compile nothing
    assert {k["hash"] for k in many} == {k["hash"] for k in few}
    assert all(k["cache_hit"] for k in many)
    print(f"{len(few)} launches of {len(seen)} kernels for 4 slices, {len(many)} for 8; "
          f"{sum(not k['cache_hit'] for k in few)} compiled (or loaded from disk) in the first frame, 0 in the second")


def test_auto_slice_count_follows_the_image_speed(tmp_path):
    duration = (HEIGHT - 1) * LINE_TIME_S + EXPOSURE_S
    motion_px = FX * SPEED_MPS * duration / DEPTH_M  # image speed fx v / d times the frame's length
    r = moving_edge(tmp_path, render_extra={"max_time_slices": 1000})
    assert r.slice_plan.count == math.ceil(motion_px / SLICE_MOTION_PX)
    # float tolerance: the speed is sampled from projected points
    assert r.slice_plan.motion_px <= SLICE_MOTION_PX * (1 + 1e-9)
    capped = moving_edge(tmp_path, render_extra={"max_time_slices": 10})
    assert capped.slice_plan.count == 10
    assert capped.slice_plan.motion_px == pytest.approx(motion_px / 10, rel=1e-9)
    fixed = moving_edge(tmp_path, render_extra={"time_slices": 5})
    assert fixed.slice_plan.count == 5


def test_still_scene_renders_one_slice(tmp_path):
    r = renderer(tmp_path, half_plane_scene(EDGE_X), line_time_s=LINE_TIME_S, exposure_s=EXPOSURE_S,
                 camera_velocity=(SPEED_MPS, 0.0, 0.0), render_extra={"time_slices": 9})
    assert r.slice_plan.count == 1 and r.slice_metadata() == {}


def test_slices_of_every_row_sum_to_its_exposure(tmp_path):
    """Light is conserved: each row's shares of the slices add up to its whole exposure."""
    for exposure in (0.0, EXPOSURE_S, 0.03):
        r = renderer(tmp_path, half_plane_scene(EDGE_X, "rectangle", (SPEED_MPS, 0.0, 0.0)),
                     line_time_s=LINE_TIME_S, exposure_s=exposure, render_extra={"time_slices": 7})
        np.testing.assert_allclose(r.slice_plan.weights.sum(axis=0), 1.0, atol=1e-12)


@pytest.mark.parametrize("mover", ["camera", "object"])
def test_ground_truth_labels_each_row_at_mid_exposure(tmp_path, mover):
    """The instance mask's edge in row r is where the edge is at r lt + E/2.

    Pixel centres are integers: pixel u is on the object iff u >= u_edge(r).
    Tolerance: exact (1e-3 px, float32 rays) for camera motion; for a moving
    object, half a slice's motion (rows share one pose per slice, at their
    mean label time).
    """
    v_cam = (SPEED_MPS, 0.0, 0.0) if mover == "camera" else (0.0, 0.0, 0.0)
    v_obj = (SPEED_MPS, 0.0, 0.0) if mover == "object" else (0.0, 0.0, 0.0)
    r = renderer(tmp_path, half_plane_scene(EDGE_X, "rectangle", v_obj), line_time_s=LINE_TIME_S,
                 exposure_s=EXPOSURE_S, camera_velocity=v_cam)
    gt = r.ground_truth()
    t = np.arange(HEIGHT) * LINE_TIME_S + EXPOSURE_S / 2
    relative = SPEED_MPS if mover == "object" else -SPEED_MPS
    edge = CX + FX * (EDGE_X + relative * t) / DEPTH_M
    tol = 1e-3 if mover == "camera" else r.slice_plan.motion_px / 2 + 1e-3
    on = gt["id"] > 0
    on_rows, on_cols = on.nonzero()
    assert np.all(on_cols >= edge[on_rows] - tol)
    off_rows, off_cols = (~on).nonzero()
    assert np.all(off_cols < edge[off_rows] + tol)
    np.testing.assert_allclose(gt["Z"][on], DEPTH_M, rtol=1e-5)  # planar depth of the plane z = -d


def _config(tmp_path, render_table: str) -> str:
    write(tmp_path / "scene.toml", half_plane_scene(EDGE_X, "rectangle", (SPEED_MPS, 0.0, 0.0)))
    return str(write(tmp_path / "frame.toml", f"""
        name = "moving"
        [scene]
        file = "scene.toml"
        [camera]
        width = 64
        height = 48
        fx = {FX}
        position = [0.0, 0.0, 0.0]
        look_at = [0.0, 0.0, -1.0]
        [render]
        spp = {SPP}
        max_depth = 1
        {render_table}
        [sensor]
        exposure_s = {EXPOSURE_S}
        [sensor.rolling_shutter]
        line_time_us = {LINE_TIME_S * 1e6}
        [outputs]
        exr = false
        raw = false
        """))


def test_frame_metadata_records_the_slices(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["image", _config(tmp_path, "time_slices = 6"), "--out", str(out), "--quiet"]) == 0
    meta = json.loads((out / "moving.json").read_text())["render"]
    assert meta["time_slices"] == 6
    bounds = np.array(meta["slice_bounds_s"])
    np.testing.assert_allclose(bounds[[0, -1]], [0.0, (HEIGHT - 1) * LINE_TIME_S + EXPOSURE_S])
    np.testing.assert_allclose(meta["slice_motion_px"], FX * SPEED_MPS * bounds[-1] / DEPTH_M / 6)


@pytest.mark.parametrize("table, key", [("time_slices = 0", "render.time_slices"),
                                        ('time_slices = "many"', "render.time_slices"),
                                        ("max_time_slices = 0", "render.max_time_slices")])
def test_bad_slice_settings_are_config_errors(tmp_path, capsys, table, key):
    out = tmp_path / "out"
    assert cli.main(["image", _config(tmp_path, table), "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f": {key}: " in lines[0], lines
    assert not out.exists() or not any(out.iterdir())


# ------------------------------------------------------------ render.engine.motion.MovingObjects
MOVERS = """
[[objects]]
name = "ball"
shape = "sphere"
radius = 0.2
position = [-0.5, 0.0, -3.0]
velocity_mps = [2.0, 1.0, 0.0]

[[objects]]
name = "crate"
shape = "box"
size = [0.3, 0.3, 0.3]
position = [0.6, 0.0, -3.0]
velocity_mps = [0.0, -1.5, 0.5]

[[objects]]
name = "wall"
shape = "rectangle"
size = [8.0, 8.0]
position = [0.0, 0.0, -6.0]
"""


def ray_towards(mi, origin, target):
    """A Mitsuba ray from ``origin`` towards ``target``, and the vector between them."""
    d = np.asarray(target, float) - origin
    ray = mi.Ray3f(mi.Point3f(*map(float, origin)), mi.Vector3f(*map(float, d / np.linalg.norm(d))))
    return ray, d


def test_moving_objects_are_where_their_velocity_puts_them(tmp_path):
    """After ``set_time(t)`` Mitsuba's own ray intersection finds each mover at ``position + v t``.

    Sphere (posed by ``to_world``): a ray from the origin at the moved centre
    hits it at ``|c + v t| - r``. Box (a mesh, vertices shifted): a ray
    towards the moved centre of its face turned to the camera hits that face
    there. Float32 intersection: 1e-5 relative.
    """
    from render.engine.motion import MovingObjects
    from render.engine.setup import start

    write(tmp_path / "movers.toml", MOVERS)
    raw = {"scene": {"file": "movers.toml"},
           "camera": {"width": 32, "height": 24, "fx": 30.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0]},
           "render": {"spp": 1, "max_depth": 1}}
    loaded = validate_frame(tmp_path / "movers_cfg.toml", raw)
    r = engine(loaded, exposure_s=0.01)
    mi = start()
    moving = MovingObjects(r.scene, loaded.scene.objects)
    assert moving and [c.shape for c, _ in moving.bbox_corners] == [(8, 3), (8, 3)]  # the wall does not move
    assert isinstance(r.moving, MovingObjects)
    origin = np.zeros(3)
    worst = 0.0
    for t in (0.0, 0.05, 0.2):
        moving.set_time(t)
        assert moving.time_s == t
        ball = np.array([-0.5, 0.0, -3.0]) + t * np.array([2.0, 1.0, 0.0])
        ray, d = ray_towards(mi, origin, ball)
        hit = float(r.scene.ray_intersect(ray).t[0])
        worst = max(worst, abs(hit / (np.linalg.norm(d) - 0.2) - 1))
        face = np.array([0.6, 0.0, -3.0 + 0.15]) + t * np.array([0.0, -1.5, 0.5])  # the box's face towards the camera
        ray, d = ray_towards(mi, origin, face)
        hit = float(r.scene.ray_intersect(ray).t[0])
        worst = max(worst, abs(hit / np.linalg.norm(d) - 1))
        # where the ball was at time 0 there is only the wall now (it moved 0.45 m > its radius)
        if t == 0.2:
            ray, d = ray_towards(mi, origin, [-0.5, 0.0, -3.0])
            assert float(r.scene.ray_intersect(ray).t[0]) == pytest.approx(6.0 * np.linalg.norm(d) / 3.0, rel=1e-5)
    print(f"movers found at position + v t by Mitsuba's intersector: largest relative error {worst:.1e} (limit 1e-5)")
    assert worst < 1e-5
    # the box's corners at time 0: its axis-aligned bounds, for the image-speed estimate of the slice count
    corners, v = moving.bbox_corners[1]
    np.testing.assert_allclose(corners.min(axis=0), [0.45, -0.15, -3.15], atol=1e-6)
    np.testing.assert_allclose(corners.max(axis=0), [0.75, 0.15, -2.85], atol=1e-6)
    assert v.tolist() == [0.0, -1.5, 0.5]


def test_a_still_scene_has_no_moving_objects(tmp_path):
    from render.engine.motion import MovingObjects

    write(tmp_path / "still.toml", MOVERS.replace("velocity_mps", "# velocity_mps"))
    raw = {"scene": {"file": "still.toml"},
           "camera": {"width": 32, "height": 24, "fx": 30.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0]}}
    loaded = validate_frame(tmp_path / "still_cfg.toml", raw)
    r = engine(loaded)
    assert not MovingObjects(r.scene, loaded.scene.objects)
