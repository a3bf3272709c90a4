"""Rolling shutter and motion blur against the textbook formulas.

A bright vertical edge (an emissive half-plane, radiance 1, against black)
faces the camera at distance ``d``. Row ``r`` of a rolling shutter exposes
over ``[r lt, r lt + E]``, so when the edge moves sideways at ``v`` relative
to the camera its image in row ``r`` is, on average over the exposure, at

    u(r) = u0 + fx * v * (r * lt + E / 2) / d

(pinhole, the edge at constant depth): a shear of ``fx v lt / d`` px per
row, none for ``lt = 0``, and a motion blur ``b = fx v E / d`` px wide.

The edge position in a row is measured from the row's total light: a pixel
``i`` covers ``[i - 0.5, i + 0.5]`` and takes the share of it right of the
edge, so for a unit step ``sum_i p_i = W - 0.5 - u`` exactly, and for a
blurred step the same sum gives the mean position over the exposure.

Tolerances. The shear must match within 3 % (the issue's acceptance
criterion). Its Monte Carlo error is far smaller: only the one or two edge
pixels of a row are noisy (coverage of 16 stratified samples, measured
residual ~0.03 px per row), which over 48 rows gives a slope error of
~3e-4 px/row, 0.15 % of the 0.2 px/row shear. Moving objects are posed
once per time slice; with the automatic slice count an object moves at most
0.25 px per slice, so a row's edge is off by at most ~0.125 px, which again
averages out in the slope (measured 0.02 %). "No shear" is a slope within 5
standard errors of zero (the standard error from the fit's own residuals).
"""

from __future__ import annotations

import numpy as np
import pytest

from render.config import validate_frame
from render.engine.core import Engine
from tests.helpers import engine, write

WIDTH, HEIGHT = 64, 48
FX, FY = 64.0, 72.0  # fy differs: a vertical edge's shear depends on fx only
CX = (WIDTH - 1) / 2
DEPTH_M = 2.0
SPP = 16
#: shear per row used by the tests (px/row) and the line time that gives it
SHEAR_PX = 0.2
LINE_TIME_S = 1e-3
SPEED_MPS = SHEAR_PX * DEPTH_M / (FX * LINE_TIME_S)  # 6.25 m/s
#: issue 3's acceptance criterion for the shear
SHEAR_RTOL = 0.03
#: stated edge of a half-plane: only this thin (m), so that a box's side face,
#: seen edge-on, adds < 0.05 % to the image motion (thickness / depth)
BOX_THICKNESS_M = 1e-3


def half_plane_scene(edge_x_m: float, shape: str = "rectangle", velocity=(0.0, 0.0, 0.0)) -> str:
    """Scene TOML: an emissive half-plane x >= edge_x_m (world) in the plane z = -DEPTH_M."""
    big = 40.0
    centre = [edge_x_m + big / 2, 0.0, -DEPTH_M]
    if shape == "rectangle":
        geometry = f"size = [{big}, {big}]"
    else:  # a thin box whose front face is the half-plane (moves through vertex_positions)
        geometry = f"size = [{big}, {big}, {BOX_THICKNESS_M}]"
        centre[2] -= BOX_THICKNESS_M / 2
    return f"""
        [[objects]]
        name = "edge"
        shape = "{shape}"
        {geometry}
        position = {centre}
        velocity_mps = {list(velocity)}
        material = {{ type = "diffuse", color = [0.0, 0.0, 0.0] }}
        emitter = {{ radiance = [1.0, 1.0, 1.0] }}
        """


def renderer(tmp_path, scene: str, *, line_time_s: float, exposure_s: float, camera_velocity=(0.0, 0.0, 0.0),
             camera_dps=(0.0, 0.0, 0.0), render_extra=None) -> Engine:
    """An Engine for a camera at the origin looking down -z (camera x = world x, y = -world y)."""
    write(tmp_path / "scene.toml", scene)
    raw = {
        "scene": {"file": "scene.toml"},
        "camera": {"width": WIDTH, "height": HEIGHT, "fx": FX, "fy": FY, "position": [0.0, 0.0, 0.0],
                   "look_at": [0.0, 0.0, -1.0], "up": [0.0, 1.0, 0.0],
                   "motion": {"linear_velocity_mps": list(camera_velocity), "angular_velocity_dps": list(camera_dps)}},
        "render": {"spp": SPP, "max_depth": 1, **(render_extra or {})},
    }
    loaded = validate_frame(tmp_path / "frame.toml", raw)
    return engine(loaded, exposure_s, line_time_s)


def render(r: Engine, seed: int = 7, spp: int = SPP) -> np.ndarray:
    """Red channel of the beauty render, (H, W)."""
    counts = r.pass_counts(spp)
    return r.radiance(counts, [seed + i for i in range(len(counts))])[..., 0].astype(np.float64)


def edge_positions(img: np.ndarray) -> np.ndarray:
    """Sub-pixel edge position of each row (px), from the row's total light."""
    return img.shape[1] - 0.5 - img.sum(axis=1)


def fit_line(y: np.ndarray):
    """Least-squares slope, intercept and the slope's standard error over the rows."""
    rows = np.arange(len(y), dtype=float)
    A = np.stack([rows, np.ones_like(rows)], axis=1)
    (slope, intercept), *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ np.array([slope, intercept])
    se = np.sqrt(resid @ resid / (len(y) - 2) / np.sum((rows - rows.mean()) ** 2))
    return slope, intercept, se


def predicted_edge(edge_x_m, relative_speed_mps, line_time_s, exposure_s):
    """u(r) of the module docstring, the textbook pinhole projection at the mean row time."""
    t = np.arange(HEIGHT) * line_time_s + exposure_s / 2
    return CX + FX * (edge_x_m + relative_speed_mps * t) / DEPTH_M


def blur_width_px(img: np.ndarray) -> float:
    """Width ``b`` of a box motion blur of a rising edge, from its second moment.

    The differences of a row's pixel values sample the pixel box convolved
    twice with itself and once with the blur box, whose variance is
    ``(1 + 1 + b^2) / 12``; rows are averaged first.
    """
    profile = img.mean(axis=0)
    d = np.diff(profile)
    x = np.arange(len(d)) + 0.5
    mean = np.sum(d * x) / np.sum(d)
    var = np.sum(d * (x - mean) ** 2) / np.sum(d)
    return float(np.sqrt(12.0 * var - 2.0))


# ---------------------------------------------------------------- shear
def test_camera_translation_shears_by_fx_v_lt_over_d(tmp_path):
    exposure = 1e-4
    edge_x = 0.17  # the edge moves left by fx v T / d ~ 9.6 px over the frame
    r = renderer(tmp_path, half_plane_scene(edge_x), line_time_s=LINE_TIME_S, exposure_s=exposure,
                 camera_velocity=(SPEED_MPS, 0.0, 0.0))
    e = edge_positions(render(r))
    slope, intercept, se = fit_line(e)
    expected = -FX * SPEED_MPS * LINE_TIME_S / DEPTH_M
    print(f"camera: slope {slope:.5f} px/row (expected {expected:.5f}, se {se:.1e})")
    assert abs(slope - expected) <= SHEAR_RTOL * abs(expected)
    # the rows really sit at r lt + E/2: each row within 0.1 px (noise ~0.03 px)
    np.testing.assert_allclose(e, predicted_edge(edge_x, -SPEED_MPS, LINE_TIME_S, exposure), atol=0.1)


@pytest.mark.parametrize("shape", ["rectangle", "box"])  # to_world vs. vertex_positions
def test_moving_object_shears_by_fx_v_lt_over_d(tmp_path, shape):
    exposure = 1e-4
    edge_x = -0.17
    r = renderer(tmp_path, half_plane_scene(edge_x, shape, (SPEED_MPS, 0.0, 0.0)), line_time_s=LINE_TIME_S, exposure_s=exposure)
    img = render(r)
    e = edge_positions(img)
    slope, intercept, se = fit_line(e)
    expected = FX * SPEED_MPS * LINE_TIME_S / DEPTH_M
    print(f"{shape}: {r.slice_plan.count} slices, {r.slice_plan.motion_px:.3f} px each; slope {slope:.5f} px/row (expected {expected:.5f}, se {se:.1e})")
    assert r.slice_plan.count > 1
    assert abs(slope - expected) <= SHEAR_RTOL * abs(expected)
    # every row within the pose error (half a slice's motion) plus 0.1 px of noise
    tol = r.slice_plan.motion_px / 2 + 0.1
    np.testing.assert_allclose(e, predicted_edge(edge_x, SPEED_MPS, LINE_TIME_S, exposure), atol=tol)
    # the slices of each row sum to its whole exposure: pixels inside the emitter stay 1
    # (float32 accumulation over the slices: ~1e-6)
    np.testing.assert_allclose(img[:, -4:], 1.0, atol=1e-5)


@pytest.mark.parametrize("mover", ["camera", "object"])
def test_global_shutter_does_not_shear(tmp_path, mover):
    exposure = 2e-3
    speed = SPEED_MPS
    cam_v = (speed, 0.0, 0.0) if mover == "camera" else (0.0, 0.0, 0.0)
    obj_v = (speed, 0.0, 0.0) if mover == "object" else (0.0, 0.0, 0.0)
    r = renderer(tmp_path, half_plane_scene(0.0, "rectangle", obj_v), line_time_s=0.0, exposure_s=exposure, camera_velocity=cam_v)
    slope, intercept, se = fit_line(edge_positions(render(r)))
    print(f"{mover}: slope {slope:.2e} px/row (se {se:.1e})")
    assert abs(slope) <= 5 * se + 1e-6


def test_camera_rotation_rolls_by_the_yaw_of_each_row(tmp_path):
    """A yawing camera: row r sees the edge at angle atan(x_e / d) + w t_r (exact, not small-angle)."""
    exposure = 1e-4
    rate_dps = 200.0  # about world +y: the camera turns towards -x, the image moves right
    edge_x = -0.4
    r = renderer(tmp_path, half_plane_scene(edge_x), line_time_s=LINE_TIME_S, exposure_s=exposure, camera_dps=(0.0, rate_dps, 0.0))
    e = edge_positions(render(r))
    t = np.arange(HEIGHT) * LINE_TIME_S + exposure / 2
    expected = CX + FX * np.tan(np.arctan(edge_x / DEPTH_M) + np.radians(rate_dps) * t)
    shear = np.polyfit(np.arange(HEIGHT), expected, 1)[0]
    slope = fit_line(e)[0]
    print(f"rotation: slope {slope:.5f} px/row (expected {shear:.5f})")
    assert abs(slope - shear) <= SHEAR_RTOL * abs(shear)
    np.testing.assert_allclose(e, expected, atol=0.1)


# ---------------------------------------------------------------- motion blur
@pytest.mark.parametrize("mover", ["camera", "object"])
def test_motion_blur_width_is_fx_v_exposure_over_d(tmp_path, mover):
    """Global shutter, long exposure: the edge is a ramp b = fx v E / d wide.

    Tolerance 3 %: the moment estimate has a sampling bias below 0.3 % for
    b ~ 4.5 px (Poisson summation of the pixel grid; -0.2 % for this edge
    phase, computed from the exact profile), and Monte Carlo noise: the
    camera's rays sample time at random, 0.9 % (1 sigma over seeds) at
    16 spp, so 64 spp are used (~0.45 %); the object's time slices are 18
    fixed poses (which change the box's variance by < 1 / 18^2), 0.05 %.
    """
    exposure = 0.01
    speed = 4.5 * DEPTH_M / (FX * exposure)  # b = 4.5 px
    cam_v = (-speed, 0.0, 0.0) if mover == "camera" else (0.0, 0.0, 0.0)
    obj_v = (speed, 0.0, 0.0) if mover == "object" else (0.0, 0.0, 0.0)
    edge_x = -0.07
    r = renderer(tmp_path, half_plane_scene(edge_x, "rectangle", obj_v), line_time_s=0.0, exposure_s=exposure, camera_velocity=cam_v)
    img = render(r, spp=64)
    b = blur_width_px(img)
    expected = FX * speed * exposure / DEPTH_M
    print(f"{mover}: blur {b:.4f} px (expected {expected:.4f}); slices {r.slice_plan.count}")
    assert abs(b - expected) <= 0.03 * expected
    # and the blurred edge sits at the mean position over the exposure
    np.testing.assert_allclose(edge_positions(img).mean(), predicted_edge(edge_x, speed, 0.0, exposure)[0], atol=0.05)
