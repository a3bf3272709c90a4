"""The equirectangular (360 degree) camera: geometry, config, rendered point sources, ground truth, exports.

Reference: the longitude/latitude map of DESIGN.md written out by hand
(:func:`lon_lat_pixels`): ``u = (lon + pi) / 2 pi W - 0.5`` with
``lon = atan2(x, z)``, ``v = (lat + pi/2) / pi H - 0.5`` with
``lat = asin(y / |X|)`` in the camera frame (+y down).

Point sources. Ten emissive spheres 2 degrees in angular radius (5.7 px
across at the equator, a 512 x 256 panorama) at longitudes and latitudes
all round the sphere, rendered through a rotated camera: on the equator,
two across the seam (one centred on it at lon = 180 degrees, one a degree
beside it), and four between 80 and 87 degrees from the equator, north and
south, where the image of a sphere is stretched up to 19 times along the
rows. Each sphere's image is the region inside its rim (the cone of
directions it fills) mapped by the formula; the radiance-weighted centroid
of the render must lie within 0.1 px of that region's area centroid (the
acceptance criterion; columns unwrapped across the seam). The distance of
that centroid from the formula's pixel of the sphere's centre (the
mapping's curvature across the sphere, largest near the poles) is printed
as well. Budget: as for the pinhole spheres of test_projection_render.py
(pixel discretisation ~0.015 px, Monte Carlo noise at 32 spp), float32 rays.

Ground truth: Z holds the distance (docs/ground_truth.md), checked from
inside a sphere (Z = distance = its radius at every pixel) and against the
analytic distance to a plane.
"""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np
import pytest

from render.api import load_config
from render.camera.projection import pixel_rays, project_camera, project_points
from render.config import validate_frame
from render.dataset.exporters import CV_TO_GL, camera_to_world_gl, transforms_json, write_exports
from render.seeds import FrameSeeds
from tests.helpers import MINIMAL_CONFIG, config_problems, engine

W, H = 512, 256
SPP = 32
CENTROID_TOL_PX = 0.1
ALPHA = math.radians(2.0)
#: (longitude deg, latitude deg, distance m); latitude > 0 is below the equator (+y down)
SOURCES = [(0, 0, 2.0), (60, 30, 1.5), (-120, -45, 2.5), (179, 10, 1.8), (180, -20, 2.0), (-90, 5, 1.2),
           (30, 80, 2.2), (-150, -82, 1.7), (100, 87, 2.0), (-60, -86, 1.9)]
POSITION = np.array([0.2, 1.3, -0.6])
ROTATION = cv2.Rodrigues(np.array([0.25, 0.6, -0.15]))[0]  # world -> camera


def lon_lat_pixels(Pc, width, height):
    """DESIGN.md's map by hand: camera-frame points to (u, v)."""
    lon = np.arctan2(Pc[:, 0], Pc[:, 2])
    lat = np.arcsin(Pc[:, 1] / np.linalg.norm(Pc, axis=1))
    return np.stack([(lon + np.pi) / (2 * np.pi) * width - 0.5, (lat + np.pi / 2) / np.pi * height - 0.5], axis=1)


def unit(lon_deg, lat_deg):
    lon, lat = np.radians(lon_deg), np.radians(lat_deg)
    return np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)


def equirect_config(**camera):
    cfg = copy.deepcopy(MINIMAL_CONFIG)
    cfg["camera"] = {"model": "equirectangular", "width": W, "height": H, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0], **camera}
    return cfg


# ------------------------------------------------------------------ geometry (numpy)
def test_projection_is_longitude_and_latitude():
    cam = load_config(equirect_config()).camera
    assert np.allclose(cam.K, [[W / (2 * np.pi), 0, (W - 1) / 2], [0, H / np.pi, (H - 1) / 2], [0, 0, 1]], rtol=0, atol=1e-15)
    rng = np.random.default_rng(3)
    Pc = rng.normal(size=(5000, 3)) * rng.uniform(0.1, 10, (5000, 1))
    R = ROTATION
    t = -R @ POSITION
    Pw = (Pc - t) @ R
    ours = project_points(Pw, R, t, cam.K, None, model="equirectangular")
    assert np.abs(ours - lon_lat_pixels(Pc, W, H)).max() < 1e-9
    # the camera's axes: +z is the image centre, +x (right) is lon +90, -y (up) the top edge
    u, v = project_camera(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]), "equirectangular", cam.K)
    assert np.allclose(u, [(W - 1) / 2, 0.75 * W - 0.5, (W - 1) / 2]) and np.allclose(v, [(H - 1) / 2, (H - 1) / 2, -0.5])


def test_round_trip_everywhere_including_poles_and_seam():
    cam = load_config(equirect_config()).camera
    # every pixel edge and centre, the image's borders (the seam at u = -0.5 and W - 0.5, the poles at v = -0.5 and H - 0.5) included
    u, v = np.meshgrid(np.arange(-0.5, W, 0.5), np.arange(-0.5, H, 0.5))
    d = pixel_rays(u, v, cam.K, model="equirectangular")
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-15)
    # the directions are the formula's
    lon, lat = (u + 0.5) / W * 2 * np.pi - np.pi, (v + 0.5) / H * np.pi - np.pi / 2
    assert np.abs(d - unit(np.degrees(lon), np.degrees(lat))).max() < 1e-15
    back = np.stack(project_camera(d[..., 0], d[..., 1], d[..., 2], "equirectangular", cam.K), axis=-1)
    du = back[..., 0] - u
    du = (du + W / 2) % W - W / 2  # the seam: u = -0.5 and u = W - 0.5 are one column edge
    dv = back[..., 1] - v
    pole = (v == -0.5) | (v == H - 0.5)  # every longitude is one direction there
    err = max(np.abs(du[~pole]).max(), np.abs(dv).max())
    print(f"equirectangular pixel -> ray -> pixel: largest error {err:.2e} px (poles: v only; the seam modulo the width)")
    assert err < 1e-9
    # the poles' rays are straight up and down, whatever the column
    assert np.allclose(d[v == -0.5], [0.0, -1.0, 0.0], atol=1e-15) and np.allclose(d[v == H - 0.5], [0.0, 1.0, 0.0], atol=1e-15)
    # and ray -> pixel -> ray for directions anywhere
    rng = np.random.default_rng(8)
    dirs = rng.normal(size=(5000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    px = project_points(dirs, np.eye(3), np.zeros(3), cam.K, model="equirectangular")
    assert np.abs(pixel_rays(px[:, 0], px[:, 1], cam.K, model="equirectangular") - dirs).max() < 1e-12


# ------------------------------------------------------------------ config
@pytest.mark.parametrize("key", ["fx", "fy", "cx", "cy", "skew", "focal_length_mm", "sensor_width_mm", "fov_deg", "metres_per_pixel"])
def test_intrinsics_keys_are_refused(key):
    values = {f"camera.{key}": 90.0 if key == "fov_deg" else 2.0}
    problems = config_problems(values, equirect_config())
    assert len(problems) == 1 and problems[0][0] == f"camera.{key}", problems
    assert "an equirectangular camera takes no intrinsics" in problems[0][1]


@pytest.mark.parametrize(("values", "key", "says"), [
    ({"camera.distortion.k1": 0.1}, "camera.distortion", "no lens distortion"),
    ({"camera.image_circle_deg": 180.0}, "camera.image_circle_deg", "only for the fisheye model"),
    ({"camera.lens": {"f_number": 2.0, "focus_distance_m": 1.0}}, "camera.lens", "only the thin_lens model has a lens"),
    ({"sensor": {}}, "sensor.vignetting.natural", "no natural vignetting"),
])
def test_other_refusals(values, key, says):
    problems = config_problems(values, equirect_config())
    assert len(problems) == 1 and problems[0][0] == key and says in problems[0][1], problems


def test_json_and_field_of_view():
    cam = load_config(equirect_config(width=400, height=300)).camera  # any aspect ratio; 2:1 gives square pixels in angle
    js = cam.to_json()
    assert js["model"] == "equirectangular" and js["dist"] == [] and "image_circle_deg" not in js
    assert js["K"] == [[400 / (2 * math.pi), 0.0, 199.5], [0.0, 300 / math.pi, 149.5], [0.0, 0.0, 1.0]]
    assert cam.fov_deg() == (360.0, 180.0)
    # a sensor without natural vignetting: the camera equation applies as on the axis everywhere
    from render.sensor.photometry import relative_illumination

    loaded = load_config(equirect_config(), {"sensor.vignetting.natural": False})
    assert np.all(relative_illumination(loaded.camera, loaded.cfg.sensor.vignetting) == 1.0)


def test_render_check_reports_the_panorama(tmp_path, capsys):
    import tomli_w

    from render.cli import main

    path = tmp_path / "equirect.toml"
    path.write_text(tomli_w.dumps(equirect_config()))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "camera       equirectangular, 512 x 256 px" in out and "(px per radian of longitude, latitude)" in out
    assert "fov          horizontal 360.000 deg, vertical 180.000 deg" in out


def test_nerfstudio_equirectangular_and_no_colmap(tmp_path):
    cam = load_config(equirect_config()).camera
    js = dict(cam.to_json(), R=ROTATION.tolist(), t=(-ROTATION @ POSITION).tolist())
    records = [{"frame_index": 0, "camera": js, "files": {"png": {"path": "frames/000000.png"}}}]
    ns = transforms_json(records)
    assert ns["camera_model"] == "EQUIRECTANGULAR"
    assert (ns["fl_x"], ns["fl_y"], ns["cx"], ns["cy"], ns["w"], ns["h"]) == (W / 2, H, W / 2, H / 2, W, H)
    # nerfstudio's own ray generator for EQUIRECTANGULAR (nerfstudio/cameras/cameras.py), by hand:
    # pixel centres at i + 0.5, coord = ((x - cx) / fl_x, -(y - cy) / fl_y), theta = -pi coord_x,
    # phi = pi (0.5 - coord_y), direction (-sin(theta) sin(phi), cos(phi), -cos(theta) sin(phi)) in
    # OpenGL camera axes, then the frame's camera-to-world
    u, v = np.meshgrid(np.arange(0, W, 7.0), np.arange(0, H, 5.0))
    cx_, cy_ = (u + 0.5 - ns["cx"]) / ns["fl_x"], -(v + 0.5 - ns["cy"]) / ns["fl_y"]
    theta, phi = -np.pi * cx_, np.pi * (0.5 - cy_)
    d_gl = np.stack([-np.sin(theta) * np.sin(phi), np.cos(phi), -np.cos(theta) * np.sin(phi)], axis=-1)
    c2w = np.asarray(ns["frames"][0]["transform_matrix"])
    assert np.allclose(c2w, camera_to_world_gl(js["R"], js["t"]))
    d_world = d_gl @ c2w[:3, :3].T
    ours = pixel_rays(u, v, cam.K, model="equirectangular") @ ROTATION  # camera -> world
    assert np.abs(d_world - ours).max() < 1e-12
    assert np.allclose(CV_TO_GL[:3, :3] @ CV_TO_GL[:3, :3], np.eye(3))
    notes = write_exports(tmp_path, records)
    assert notes == ["colmap/ not written: COLMAP has no equirectangular camera model (transforms.json is nerfstudio's EQUIRECTANGULAR)"]
    assert (tmp_path / "transforms.json").is_file() and not (tmp_path / "colmap").exists()


# ------------------------------------------------------------------ rendered point sources
def world_centres():
    d = np.array([unit(lon, lat) * dist for lon, lat, dist in SOURCES])
    return d @ ROTATION + POSITION


@pytest.fixture(scope="module")
def sources_scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("equirect_sources") / "sources.toml"
    path.write_text("".join(f"""
[[objects]]
name = "s{i}"
shape = "sphere"
radius = {s[2] * math.sin(ALPHA)!r}
position = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]
emitter = {{ radiance = [1.0, 1.0, 1.0] }}
""" for i, (p, s) in enumerate(zip(world_centres(), SOURCES))))
    return path


def silhouette(centre_c, radius, n=1440):
    """The region a sphere fills, by hand: its rim cone mapped to (u, v), u unwrapped round the centre's column; area centroid."""
    dist = np.linalg.norm(centre_c)
    c = centre_c / dist
    alpha = math.asin(radius / dist)
    e1 = np.cross(c, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)[:, None]
    rim = math.cos(alpha) * c + math.sin(alpha) * (np.cos(phi) * e1 + np.sin(phi) * e2)
    p = lon_lat_pixels(rim, W, H)
    u0 = lon_lat_pixels(c[None], W, H)[0, 0]
    p[:, 0] = u0 + (p[:, 0] - u0 + W / 2) % W - W / 2
    x, y = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area), p


def test_point_sources_land_at_their_longitude_and_latitude(sources_scene):
    raw = {"scene": {"file": str(sources_scene)},
           "camera": {"model": "equirectangular", "width": W, "height": H, "R": ROTATION.tolist(), "t": (-ROTATION @ POSITION).tolist()},
           "render": {"spp": SPP, "max_depth": 1}}
    loaded = validate_frame(sources_scene.parent / "equirect.toml", raw)
    js = loaded.camera.to_json()
    renderer = engine(loaded)
    counts = renderer.pass_counts(SPP)
    lum = renderer.radiance(counts, FrameSeeds(0).mitsuba(len(counts))).mean(axis=2)
    gt = renderer.ground_truth()
    R, t = np.asarray(js["R"]), np.asarray(js["t"])
    errors, shifts, total = [], [], 0.0
    for i, (centre, s) in enumerate(zip(world_centres(), SOURCES)):
        Pc = R @ centre + t
        ref, rim = silhouette(Pc, s[2] * math.sin(ALPHA))
        lo, hi = np.floor(rim.min(axis=0)).astype(int) - 2, np.ceil(rim.max(axis=0)).astype(int) + 2
        rows = np.arange(max(lo[1], 0), min(hi[1], H - 1) + 1)
        cols = np.arange(lo[0], hi[0] + 1)  # unwrapped; the image column is cols mod W
        w = lum[np.ix_(rows, cols % W)]
        measured = np.array([(w * cols[None, :]).sum(), (w * rows[:, None]).sum()]) / w.sum()
        total += w.sum()
        err = measured - ref
        err[0] = (err[0] + W / 2) % W - W / 2
        errors.append(np.hypot(*err))
        centre_px = lon_lat_pixels(Pc[None], W, H)[0]
        shift = ref - centre_px
        shift[0] = (shift[0] + W / 2) % W - W / 2
        shifts.append(np.hypot(*shift))
        assert gt["id"][int(round(measured[1])), int(round(measured[0])) % W] == i + 1
    errors = np.array(errors)
    lat = np.abs([s[1] for s in SOURCES])
    seam = [abs(abs(s[0]) - 180) < 2 for s in SOURCES]
    print(f"equirectangular point sources vs their longitude/latitude: largest error {errors.max():.4f} px, mean {errors.mean():.4f} px "
          f"(limit {CENTROID_TOL_PX} px); across the seam {errors[seam].max():.4f} px; 80-87 deg from the equator {errors[lat >= 80].max():.4f} px; "
          f"region centroid vs the centre's pixel: up to {max(shifts):.3f} px (near the poles)")
    assert errors.max() < CENTROID_TOL_PX, errors
    assert total == pytest.approx(lum.sum(), rel=1e-6)  # every sphere is where it should be, and only there


def test_kernel_rays_are_the_numpy_geometry(sources_scene):
    """The traced ray generator (float32, Dr.Jit) against render.camera.projection.pixel_rays (float64), seam and poles included."""
    from tests.engine.test_fisheye_render import sample_rays

    raw = {"scene": {"file": str(sources_scene)},
           "camera": {"model": "equirectangular", "width": W, "height": H, "R": ROTATION.tolist(), "t": (-ROTATION @ POSITION).tolist()},
           "render": {"spp": 1, "max_depth": 1}}
    loaded = validate_frame(sources_scene.parent / "equirect_rays.toml", raw)
    cam = loaded.camera
    u, v = np.meshgrid(np.linspace(-0.5, W - 0.5, 65), np.linspace(-0.5, H - 0.5, 33))
    o, d, w, _ = sample_rays(engine(loaded).sensor, u, v, W, H)
    ref = pixel_rays(u.ravel(), v.ravel(), cam.K, model="equirectangular") @ cam.R
    err = np.abs(d - ref).max()
    print(f"equirectangular kernel rays vs numpy: largest direction difference {err:.2e} (float32)")
    assert err < 2e-5 and np.all(w == 1.0) and np.allclose(o, cam.centre, atol=1e-6)


# ------------------------------------------------------------------ ground truth
def test_z_holds_the_distance(tmp_path):
    (tmp_path / "scene.toml").write_text("""
[[objects]]
name = "enclosure"
shape = "sphere"
radius = 2.5
position = [0.2, 1.3, -0.6]
material = { type = "diffuse", color = [0.5, 0.5, 0.5], two_sided = true }

[[objects]]
name = "plane"
shape = "rectangle"
size = [1.5, 1.5]
position = [0.2, 1.3, 0.4]
rotation_deg = [0.0, 180.0, 0.0]
material = { type = "diffuse", color = [0.5, 0.5, 0.5] }
""")
    raw = {"scene": {"file": str(tmp_path / "scene.toml")},
           "camera": {"model": "equirectangular", "width": 128, "height": 64, "position": POSITION.tolist(), "look_at": [0.2, 1.3, 1.0]},
           "render": {"spp": 1, "max_depth": 1}}
    loaded = validate_frame(tmp_path / "gt.toml", raw)
    cam = loaded.camera
    gt = engine(loaded).ground_truth()
    assert np.array_equal(gt["Z"], gt["distance"])
    sphere = gt["id"] == 1
    assert sphere.sum() > 128 * 64 * 0.8 and (gt["id"] == 2).sum() > 200 and np.all(gt["id"] > 0)
    assert np.allclose(gt["Z"][sphere], 2.5, rtol=2e-6)
    # the plane z = 0.4 (world), 1 m in front of the camera along world +z: distance 1 / cos of the ray's angle to it
    u, v = np.meshgrid(np.arange(128.0), np.arange(64.0))
    d_world = pixel_rays(u, v, cam.K, model="equirectangular") @ cam.R
    plane = gt["id"] == 2
    expected = 1.0 / d_world[..., 2]
    assert np.abs(gt["Z"][plane] - expected[plane]).max() < 2e-5
    assert np.allclose(cam.depth(gt["position"][plane]), gt["Z"][plane], rtol=1e-5)
