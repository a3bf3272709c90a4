"""A dataset of known emissive points: per-frame labels and the exports agree with OpenCV, pycolmap and the formats' conventions.

Six small emissive spheres at known world points are rendered by
``render dataset`` from five orbiting poses with fx != fy (fx drawn per
frame, so the intrinsics vary), an off-centre principal point and
Brown-Conrady distortion (k1 drawn per frame). For every frame:

* ``cv2.projectPoints`` with the frame's JSON (K, dist, R, t) lands on the
  radiance-weighted centroid of each sphere's image within 0.15 px (the
  acceptance criterion). Error budget, as in the core projection test: the
  perspective shift of a sphere's image centre, fx alpha^2 tan(theta)
  sec^2(theta) ~ 130 (0.045 / 2.6)^2 0.35 ~ 0.014 px; pixel discretisation
  of a ~4.5 px disc ~0.015 px; Monte Carlo noise of the edge pixels at 64
  spp ~0.005 px; distortion varies by < 1e-3 over a sphere's image, so its
  curvature moves the centroid by far less. Measured: at most ~0.03 px.
* ``transforms.json`` holds the same camera in nerfstudio's conventions
  (camera-to-world, OpenGL axes: +y up, looking down -z; principal point
  +0.5 because nerfstudio samples pixel centres at i + 0.5) and per-frame
  intrinsics, since fx varies.
* the COLMAP model read by ``pycolmap`` has the same pose, and pycolmap's
  own projection (OPENCV model, pixel centres at i + 0.5) equals
  ``cv2.projectPoints`` + 0.5 to 1e-6 px.
* BOP's ``scene_camera.json`` has K, R and t in millimetres, and the 16-bit
  depth PNG is the EXR's planar depth Z in millimetres, rounded, which is the
  analytic depth of each pixel centre's (undistorted) ray, and zero exactly
  where that ray misses every sphere.
* the manifest has one line per frame with the files' sha256.
"""

from __future__ import annotations

import hashlib
import json

import cv2
import numpy as np
import pycolmap
import pytest

from render.dataset.run import run_dataset
from tests.helpers import read_exr, write

WIDTH, HEIGHT = 128, 96
FRAMES = 5
RADIUS_M = 0.045
#: acceptance criterion (issue 4); budget in the module docstring
CENTROID_TOL_PX = 0.15
#: half-size (px) of the window summed around each sphere: its ~4.5 px image and a margin
WINDOW = 5
TARGET = np.array([0.05, -0.1, 0.0])


def sphere_centres() -> np.ndarray:
    """Six world points on a jittered 3 x 2 grid, alternately 0.25 m in front and behind (m)."""
    gx, gy = np.meshgrid(np.linspace(-0.8, 0.8, 3), np.linspace(-0.35, 0.35, 2))
    jitter = np.random.default_rng(11).uniform(-0.05, 0.05, (6, 3))
    return np.stack([gx.ravel(), gy.ravel(), np.tile([0.25, -0.25], 3)], axis=1) + jitter + TARGET


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("points")
    scene = "".join(f"""
[[objects]]
name = "s{i}"
shape = "sphere"
radius = {RADIUS_M}
position = [{p[0]!r}, {p[1]!r}, {p[2]!r}]
emitter = {{ radiance = [1.0, 1.0, 1.0] }}
""" for i, p in enumerate(sphere_centres().tolist()))
    write(tmp / "points.toml", scene)
    config = write(tmp / "points_dataset.toml", f"""
        seed = 7
        [scene]
        file = "points.toml"
        [camera]
        width = {WIDTH}
        height = {HEIGHT}
        fx = 130.0
        fy = 121.0
        cx = 61.3
        cy = 49.1
        up = [0.0, 1.0, 0.0]
        [camera.distortion]
        k1 = -0.1
        k2 = 0.02
        p1 = 0.0015
        p2 = -0.001
        [render]
        spp = 64
        max_depth = 1     # only the emitters, seen directly
        [dataset]
        frames = {FRAMES}
        [dataset.vary]
        "camera.position" = {{ orbit = {{ target = {TARGET.tolist()}, radius = [2.5, 2.8], azimuth_deg = [-20.0, 20.0], elevation_deg = [-12.0, 12.0] }} }}
        "camera.fx" = {{ uniform = [124.0, 136.0] }}
        "camera.distortion.k1" = {{ uniform = [-0.15, -0.05] }}
        """)
    out = tmp / "out"
    summary = run_dataset(config, out, quiet=True)
    assert summary.rendered == FRAMES and not summary.failed
    frames = [json.loads((out / "frames" / f"{i:06d}.json").read_text()) for i in range(FRAMES)]
    return out, frames


def cv_projection(cam, points):
    rvec, _ = cv2.Rodrigues(np.asarray(cam["R"]))
    return cv2.projectPoints(points, rvec, np.asarray(cam["t"]), np.asarray(cam["K"]), np.asarray(cam["dist"]))[0][:, 0]


def test_frames_vary_pose_and_intrinsics(dataset):
    _, frames = dataset
    fx = [f["camera"]["K"][0][0] for f in frames]
    k1 = [f["camera"]["dist"][0] for f in frames]
    centres = [-np.asarray(f["camera"]["R"]).T @ np.asarray(f["camera"]["t"]) for f in frames]
    assert np.ptp(fx) > 2.0 and np.ptp(k1) > 0.02
    assert min(np.linalg.norm(a - b) for i, a in enumerate(centres) for b in centres[:i]) > 0.05
    for f in frames:
        K = np.asarray(f["camera"]["K"])
        assert K[1, 1] == 121.0 and K[0, 0] != K[1, 1]
        sampled = f["dataset"]["sampled"]
        assert sampled["camera.fx"] == K[0, 0] and sampled["camera.distortion.k1"] == f["camera"]["dist"][0]
        assert sampled["camera.look_at"] == TARGET.tolist()
        # the orbit keeps the camera at its radius from the target
        assert 2.5 <= np.linalg.norm(np.asarray(sampled["camera.position"]) - TARGET) <= 2.8


def test_opencv_projection_hits_rendered_centroids(dataset):
    out, frames = dataset
    points = sphere_centres()
    worst = []
    for i, f in enumerate(frames):
        expected = cv_projection(f["camera"], points)
        assert np.all((expected > WINDOW + 1) & (expected < [WIDTH - WINDOW - 2, HEIGHT - WINDOW - 2]))
        exr = read_exr(out / "frames" / f"{i:06d}.exr")
        lum = (exr["R"] + exr["G"] + exr["B"]) / 3.0
        total, errors = 0.0, []
        for u, v in expected:
            u0, v0 = int(round(u)), int(round(v))
            vv, uu = np.mgrid[v0 - WINDOW:v0 + WINDOW + 1, u0 - WINDOW:u0 + WINDOW + 1]
            w = lum[vv, uu]
            total += w.sum()
            errors.append(np.hypot((w * uu).sum() / w.sum() - u, (w * vv).sum() / w.sum() - v))
        worst.append(max(errors))
        assert max(errors) < CENTROID_TOL_PX, (i, errors)
        # all the light is in the windows: no sphere missing or misplaced
        assert total == pytest.approx(lum.sum(), rel=1e-6)
    print(f"centroids vs cv2.projectPoints, largest error per frame: {np.round(worst, 4).tolist()} px (limit {CENTROID_TOL_PX} px)")


def test_transforms_json_carries_the_same_cameras(dataset):
    out, frames = dataset
    tj = json.loads((out / "transforms.json").read_text())
    assert tj["camera_model"] == "OPENCV" and len(tj["frames"]) == FRAMES
    for f, t in zip(frames, tj["frames"]):
        cam = f["camera"]
        R, tvec, K, dist = (np.asarray(cam[k]) for k in ("R", "t", "K", "dist"))
        c2w = np.asarray(t["transform_matrix"])
        np.testing.assert_allclose(c2w[3], [0, 0, 0, 1])
        # camera centre; OpenGL camera axes: x right, y up (= -OpenCV y), looking down -z (= OpenCV +z)
        np.testing.assert_allclose(c2w[:3, 3], -R.T @ tvec, atol=1e-12)
        np.testing.assert_allclose(c2w[:3, 0], R[0], atol=1e-12)
        np.testing.assert_allclose(c2w[:3, 1], -R[1], atol=1e-12)
        np.testing.assert_allclose(-c2w[:3, 2], R[2], atol=1e-12)
        # per-frame intrinsics (fx varies); nerfstudio's pixel centres are at i + 0.5
        assert (t["fl_x"], t["fl_y"], t["cx"], t["cy"]) == (K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5)
        assert (t["w"], t["h"]) == (WIDTH, HEIGHT)
        assert [t["k1"], t["k2"], t["p1"], t["p2"]] == dist[:4].tolist()
        assert t["file_path"] == f"frames/{f['frame_index']:06d}.png" and (out / t["file_path"]).is_file()
        assert t["depth_file_path"] == f"depth/{f['frame_index']:06d}.png"


def test_colmap_model_read_by_pycolmap(dataset):
    out, frames = dataset
    rec = pycolmap.Reconstruction(str(out / "colmap"))
    images = {im.name: im for im in rec.images.values()}
    assert len(images) == FRAMES and len(rec.points3D) == 0
    points = sphere_centres()
    proj_err, pose_err = 0.0, 0.0
    for f in frames:
        cam = f["camera"]
        im = images[f"{f['frame_index']:06d}.png"]
        pose = im.cam_from_world()
        np.testing.assert_allclose(pose.rotation.matrix(), cam["R"], atol=1e-12)
        np.testing.assert_allclose(pose.translation, cam["t"], atol=1e-12)
        camera = rec.cameras[im.camera_id]
        assert camera.model_name == "OPENCV" and (camera.width, camera.height) == (WIDTH, HEIGHT)
        # pycolmap's own projection (pose + OPENCV distortion) against OpenCV's, half a pixel apart
        ours = np.array([im.project_point(p) for p in points])
        proj_err = max(proj_err, np.abs(ours - (cv_projection(cam, points) + 0.5)).max())
        pose_err = max(pose_err, np.abs(pose.rotation.matrix() - cam["R"]).max(), np.abs(pose.translation - cam["t"]).max())
        np.testing.assert_allclose(ours, cv_projection(cam, points) + 0.5, atol=1e-6)
    print(f"pycolmap over {len(frames)} frames: projection vs OpenCV + 0.5 {proj_err:.2e} px (limit 1e-6), "
          f"pose {pose_err:.1e} (limit 1e-12)")
    # one camera per distinct intrinsics: fx is drawn per frame
    assert len(rec.cameras) == FRAMES


#: rays closer than this to a sphere's outline are not compared (m): there float32 decides hit or miss
OUTLINE_MARGIN_M = 1e-4


def reference_depth(cam):
    """Planar depth Z (m; inf where the ray misses) of every pixel centre, and the pixels not near an outline.

    Independent of the renderer: OpenCV's iterative undistortion (to 1e-15)
    gives the ray (x, y, 1) of each pixel centre, which is intersected
    analytically with the six spheres (camera frame: centre R X + t).
    """
    K, dist, R, t = (np.asarray(cam[k], float) for k in ("K", "dist", "R", "t"))
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    xy = cv2.undistortPoints(np.stack([u, v], -1).reshape(-1, 1, 2), K, dist, criteria=crit)[:, 0]
    d = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)  # rays (x, y, 1): the ray parameter is Z
    Z = np.full(len(d), np.inf)
    clear = np.full(len(d), np.inf)
    dd = (d * d).sum(axis=1)
    for c in sphere_centres() @ R.T + t:
        b = d @ c
        miss2 = c @ c - b * b / dd  # squared distance of the sphere's centre from the ray
        clear = np.minimum(clear, np.abs(np.sqrt(np.maximum(miss2, 0.0)) - RADIUS_M))
        disc = b * b - dd * (c @ c - RADIUS_M**2)
        near = np.where(disc >= 0, (b - np.sqrt(np.maximum(disc, 0.0))) / dd, np.inf)
        Z = np.minimum(Z, near)
    return Z.reshape(HEIGHT, WIDTH), (clear > OUTLINE_MARGIN_M).reshape(HEIGHT, WIDTH)


def test_bop_scene_camera_and_depth(dataset):
    """BOP's camera in millimetres; the depth PNG is the analytic depth of each pixel's ray, in mm.

    Depth: the rendered EXR Z rounded to the millimetre (the export rule), and
    that millimetre the analytic Z of :func:`reference_depth` (within the
    rounding's 0.5 mm and float32 intersection, 1e-5 relative); on every pixel
    away from an outline the sphere-or-background decision is the analytic one.
    """
    out, frames = dataset
    sc = json.loads((out / "scene_camera.json").read_text())
    assert sorted(sc, key=int) == [str(i) for i in range(FRAMES)]
    for f in frames:
        cam, entry = f["camera"], sc[str(f["frame_index"])]
        np.testing.assert_array_equal(np.reshape(entry["cam_K"], (3, 3)), cam["K"])
        np.testing.assert_array_equal(np.reshape(entry["cam_R_w2c"], (3, 3)), cam["R"])
        np.testing.assert_allclose(entry["cam_t_w2c"], np.asarray(cam["t"]) * 1000.0, rtol=1e-15)
        assert entry["depth_scale"] == 1.0
        depth = cv2.imread(str(out / "depth" / f"{f['frame_index']:06d}.png"), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16 and depth.shape == (HEIGHT, WIDTH)
        z = read_exr(out / "frames" / f"{f['frame_index']:06d}.exr")["Z"]
        hit = np.isfinite(z)
        np.testing.assert_array_equal(depth[hit], np.rint(z[hit] * 1000.0))
        assert np.all(depth[~hit] == 0)
        ref, comparable = reference_depth(cam)
        ref_hit = np.isfinite(ref)
        wrong = int(np.sum((hit != ref_hit) & comparable))
        both = hit & ref_hit
        err_mm = np.abs(depth[both] - 1000.0 * ref[both]) - 0.5
        print(f"frame {f['frame_index']}: {hit.sum()} depth pixels (analytic {ref_hit.sum()}), {wrong} misclassified "
              f"away from outlines (limit 0); depth beyond the 0.5 mm rounding by {err_mm.max():.1e} mm "
              f"(limit {1e-5 * 1000 * ref[both].max():.3f} mm, float32)")
        assert comparable.mean() > 0.99 and ref_hit.sum() > 0
        assert wrong == 0
        assert np.all(err_mm <= 1e-5 * 1000.0 * ref[both])


def test_manifest_one_line_per_frame_with_hashes(dataset):
    out, frames = dataset
    lines = (out / "manifest.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert [r["frame_index"] for r in records] == list(range(FRAMES))
    for r, f in zip(records, frames):
        assert r["stem"] == f"{r['frame_index']:06d}" and r["seed"] == 7 and r["sampled"] == f["dataset"]["sampled"]
        assert set(r["files"]) == {"exr", "png", "json", "depth"} and r["seconds"] > 0
        for entry in r["files"].values():
            assert hashlib.sha256((out / entry["path"]).read_bytes()).hexdigest() == entry["sha256"]


def test_quaternions_match_scipy_including_half_turns():
    from scipy.spatial.transform import Rotation

    from render.dataset.exporters import rotation_to_quaternion

    rots = list(Rotation.random(200, random_state=3).as_matrix())
    # half turns about each axis and a diagonal: the trace is -1, w = 0 (Shepperd's other branches)
    rots += [Rotation.from_rotvec(np.pi * np.asarray(a) / np.linalg.norm(a)).as_matrix() for a in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0])]
    for R in rots:
        x, y, z, w = Rotation.from_matrix(R).as_quat()  # scipy: scalar last
        ref = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
        q = rotation_to_quaternion(R)
        # q and -q are the same rotation; with w = 0 either sign is right
        assert np.allclose(q, ref, atol=1e-12) or (abs(w) < 1e-12 and np.allclose(q, -ref, atol=1e-12))


def test_skewed_cameras_get_no_nerfstudio_or_colmap_files(tmp_path):
    from render.dataset.exporters import write_exports

    record = {"frame_index": 0, "files": {"png": {"path": "frames/000000.png"}},
              "camera": {"model": "pinhole", "width": 8, "height": 6, "K": [[10.0, 0.5, 4.0], [0.0, 9.0, 3.0], [0.0, 0.0, 1.0]],
                         "dist": [0.0] * 5, "R": np.eye(3).tolist(), "t": [0.0, 0.0, 1.0]}}
    notes = write_exports(tmp_path, [record])
    assert notes and "skew" in notes[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene_camera.json"]  # BOP's K takes skew


@pytest.mark.parametrize("dist", [[-0.2, 0.05, 0.001, -0.002, 0.01], [-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005]])
def test_k3_and_rational_terms_go_to_colmaps_full_opencv_model(tmp_path, dist):
    from render.dataset.exporters import write_exports

    R, _ = cv2.Rodrigues(np.array([0.1, -0.2, 0.05]))
    cam = {"model": "pinhole", "width": 80, "height": 60, "K": [[70.0, 0.0, 41.2], [0.0, 66.0, 28.7], [0.0, 0.0, 1.0]],
           "dist": dist, "R": R.tolist(), "t": [0.1, -0.05, 2.0]}
    write_exports(tmp_path, [{"frame_index": 0, "files": {"png": {"path": "frames/000000.png"}}, "camera": cam}])
    rec = pycolmap.Reconstruction(str(tmp_path / "colmap"))
    im = rec.images[1]
    assert rec.cameras[im.camera_id].model_name == "FULL_OPENCV"
    points = np.random.default_rng(1).uniform([-0.5, -0.4, -0.2], [0.5, 0.4, 0.2], (20, 3))
    ours = np.array([im.project_point(p) for p in points])
    np.testing.assert_allclose(ours, cv_projection(cam, points) + 0.5, atol=1e-6)
    assert json.loads((tmp_path / "transforms.json").read_text())["k3"] == dist[4]
