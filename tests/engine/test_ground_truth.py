"""Ground truth (Renderer.ground_truth) against analytic ray casting.

A scene of two rectangles (one facing the camera at a known distance, one
tilted) and two spheres is seen by a camera with fx != fy, an off-centre
principal point, skew and a general pose. For every pixel centre the
reference casts the OpenCV ray ``d_c = K^-1 (u, v, 1)`` (numpy's solver,
not our camera code) into the world (``d_w = R^T d_c`` from ``C = -R^T t``)
and intersects it analytically with each object; the nearest hit gives

* ``Z`` = ray parameter with ``d_c = (x, y, 1)`` (planar depth),
* ``distance`` = ``|X - C|``,
* ``normal`` = the rectangle's +z axis / ``(X - centre) / r`` for a sphere,
* ``id`` = 1 + the object's index in the scene file, 0 for no hit,

and the renderer must agree: Z and distance to 1e-4 relative (the
acceptance criterion; Mitsuba intersects in float32, ~1e-7 relative, and
Z = (X - C) . z_axis adds a few ulps of the ~6 m coordinates), normals to
1e-4 per component, ids exactly, background Z = distance = +inf.

Pixels whose ray passes within 1e-4 m of an object's outline (rectangle
edge, sphere silhouette) are left out of the comparison: there the hit or
miss is decided by float32 rounding, not by the renderer's geometry.
Objects are placed in camera coordinates and moved to the world with the
camera's pose; their ``rotation_deg`` comes from scipy's extrinsic "xyz"
Euler angles, which is the scene format's documented convention
(Rz @ Ry @ Rx).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from render.config import validate_frame
from tests.helpers import engine

WIDTH, HEIGHT = 160, 120
K = np.array([[300.0, 2.5, 83.7], [0.0, 285.0, 55.2], [0.0, 0.0, 1.0]])
R_CAM, _ = cv2.Rodrigues(np.array([0.3, -0.5, 0.2]))
C_CAM = np.array([1.0, 2.0, -3.0])
T_CAM = -R_CAM @ C_CAM
#: relative tolerance of Z and distance (acceptance criterion); see the docstring
REL_TOL = 1e-4
NORMAL_TOL = 1e-4
#: rays closer than this to an object's outline are not compared (m)
OUTLINE_MARGIN_M = 1e-4

FLIP = np.diag([1.0, -1.0, -1.0])  # local +z towards the camera (-z_c), det +1


def tilted(deg_x, deg_y):
    """Camera-frame orientation: facing the camera, then turned about the camera's x and y axes."""
    return Rotation.from_euler("xy", [deg_x, deg_y], degrees=True).as_matrix() @ FLIP


#: objects in camera coordinates: (name, kind, centre, size or radius, orientation)
OBJECTS = [
    ("facing", "rectangle", np.array([-0.45, -0.35, 3.0]), (0.6, 0.5), FLIP),
    ("tilted", "rectangle", np.array([0.1, 0.05, 5.5]), (2.4, 2.0), tilted(20.0, 35.0)),
    ("sphere_near", "sphere", np.array([0.5, 0.3, 2.5]), 0.3, np.eye(3)),
    ("sphere_far", "sphere", np.array([-0.35, 0.55, 4.2]), 0.4, np.eye(3)),
]


def to_world(centre_c, orient_c):
    """World position and orientation of something given in camera coordinates."""
    return R_CAM.T @ centre_c + C_CAM, R_CAM.T @ orient_c


def scene_toml(objects) -> str:
    text = ""
    for name, kind, centre_c, size, orient_c in objects:
        pos, M = to_world(centre_c, orient_c)
        pos = pos.tolist()
        angles = Rotation.from_matrix(M).as_euler("xyz", degrees=True).tolist()
        geometry = f"size = [{size[0]!r}, {size[1]!r}]" if kind == "rectangle" else f"radius = {size!r}"
        text += f"""
[[objects]]
name = "{name}"
shape = "{kind}"
{geometry}
position = [{pos[0]!r}, {pos[1]!r}, {pos[2]!r}]
rotation_deg = [{angles[0]!r}, {angles[1]!r}, {angles[2]!r}]
"""
    return text + '\n[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n'


def camera_cfg(model="pinhole"):
    pose = {"R": R_CAM.tolist(), "t": T_CAM.tolist()}
    if model == "pinhole":
        return {"model": "pinhole", "width": WIDTH, "height": HEIGHT, "fx": K[0, 0], "fy": K[1, 1],
                "cx": K[0, 2], "cy": K[1, 2], "skew": K[0, 1], **pose}
    # thin lens: ground truth uses the chief ray, so K alone decides it
    return {"model": "thin_lens", "width": WIDTH, "height": HEIGHT, "sensor_width_mm": 6.0, **pose,
            "lens": {"focal_length_mm": 12.0, "f_number": 1.4, "focus_distance_m": 3.0}}


def load(folder, objects, model="pinhole", name="scene"):
    scene = folder / f"{name}.toml"
    scene.write_text(scene_toml(objects))
    raw = {"scene": {"file": str(scene)}, "camera": camera_cfg(model), "render": {"spp": 1}}
    return validate_frame(folder / "gt.toml", raw)


# ----------------------------------------------------------------- reference
def pixel_rays(Kmat):
    """Camera-frame directions (H, W, 3) with z = 1 through every pixel centre, by solving K d = (u, v, 1)."""
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    uv1 = np.stack([u, v, np.ones_like(u)], axis=-1)
    return np.linalg.solve(Kmat, uv1.reshape(-1, 3).T).T.reshape(HEIGHT, WIDTH, 3)


def intersect(origin_c, dir_c, kind, centre_c, size, orient_c):
    """Ray parameter t (inf on a miss; the direction has z = 1 in camera space) and outline clearance (m).

    Everything in camera coordinates: origin (H, W, 3), directions (H, W, 3).
    """
    if kind == "rectangle":
        n = orient_c[:, 2]
        t = ((centre_c - origin_c) @ n) / (dir_c @ n)
        local = (origin_c + t[..., None] * dir_c - centre_c) @ orient_c
        clearance = np.minimum(size[0] / 2 - np.abs(local[..., 0]), size[1] / 2 - np.abs(local[..., 1]))
    else:
        oc = origin_c - centre_c
        a = (dir_c * dir_c).sum(-1)
        b = (oc * dir_c).sum(-1)
        c = (oc * oc).sum(-1) - size**2
        disc = b * b - a * c
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
        # clearance: radius minus the distance of the centre from the ray's line
        line_dist = np.sqrt(np.maximum((oc * oc).sum(-1) - b * b / a, 0.0))
        clearance = size - line_dist
    hit = (clearance > 0) & (t > 0)
    return np.where(hit, t, np.inf), clearance


def reference(objects, origin_c, dir_c):
    """Analytic labels (camera-frame rays): Z, distance, world normal, id, and the mask of comparable pixels."""
    ts, clear = [], []
    for _, kind, centre, size, orient in objects:
        t, c = intersect(origin_c, dir_c, kind, centre, size, orient)
        ts.append(t)
        clear.append(np.abs(c))
    ts = np.array(ts)
    nearest = np.argmin(ts, axis=0)
    t = np.take_along_axis(ts, nearest[None], 0)[0]
    hit = np.isfinite(t)
    ids = np.where(hit, nearest + 1, 0)
    comparable = np.min(clear, axis=0) > OUTLINE_MARGIN_M
    X_c = origin_c + np.where(hit, t, 0.0)[..., None] * dir_c
    normal_c = np.zeros_like(X_c)
    for i, (_, kind, centre, size, orient) in enumerate(objects):
        sel = ids == i + 1
        normal_c[sel] = orient[:, 2] if kind == "rectangle" else (X_c[sel] - centre) / size
    normal_w = normal_c @ R_CAM  # rows: R^T n
    Z = np.where(hit, t * dir_c[..., 2], np.inf)
    return {"Z": Z, "X_c": X_c, "normal": normal_w, "id": ids, "hit": hit, "comparable": comparable}


def pinhole_reference(objects, Kmat):
    d = pixel_rays(Kmat)
    ref = reference(objects, np.zeros_like(d), d)
    ref["distance"] = np.where(ref["hit"], np.linalg.norm(ref["X_c"], axis=-1), np.inf)  # |X - C|
    return ref


# ------------------------------------------------------------------- tests
@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("gt")


@pytest.fixture(scope="module")
def pinhole(folder):
    loaded = load(folder, OBJECTS)
    return engine(loaded).ground_truth()


def check(gt, ref):
    m = ref["comparable"]
    assert m.mean() > 0.99  # only outline pixels are left out
    hit = m & ref["hit"]
    back = m & ~ref["hit"]
    assert hit.sum() > 0.25 * m.sum() and back.sum() > 100  # objects and background both seen
    z_err = np.max(np.abs(gt["Z"][hit] / ref["Z"][hit] - 1))
    d_err = np.max(np.abs(gt["distance"][hit] / ref["distance"][hit] - 1))
    n_err = np.max(np.abs(gt["normal"][hit] - ref["normal"][hit]))
    ids_off = int(np.sum(gt["id"][m] != ref["id"][m]))
    print(f"ground truth vs analytic rays over {hit.sum()} px: Z rel. error {z_err:.2e}, distance {d_err:.2e} "
          f"(limit {REL_TOL:g}), normal {n_err:.2e} (limit {NORMAL_TOL:g}), {ids_off} wrong ids (limit 0)")
    np.testing.assert_array_equal(gt["id"][m], ref["id"][m])
    np.testing.assert_allclose(gt["Z"][hit], ref["Z"][hit], rtol=REL_TOL, atol=0)
    np.testing.assert_allclose(gt["distance"][hit], ref["distance"][hit], rtol=REL_TOL, atol=0)
    np.testing.assert_allclose(gt["normal"][hit], ref["normal"][hit], rtol=0, atol=NORMAL_TOL)
    assert np.all(np.isposinf(gt["Z"][back])) and np.all(np.isposinf(gt["distance"][back]))
    assert np.all(gt["normal"][back] == 0)


def test_pinhole_ground_truth_is_exact(pinhole):
    """fx != fy, off-centre (cx, cy), skew, rotated and translated pose."""
    ref = pinhole_reference(OBJECTS, K)
    # every object is in view, and the rendered ids say so
    assert {int(i) for i in np.unique(pinhole["id"])} == set(range(len(OBJECTS) + 1))
    check(pinhole, ref)


def test_facing_plane_depth_is_its_distance(pinhole):
    """The rectangle facing the camera has Z = 3 m at every pixel it covers."""
    ref = pinhole_reference(OBJECTS, K)
    sel = ref["comparable"] & (ref["id"] == 1)
    assert sel.sum() > 500
    err = np.max(np.abs(pinhole["Z"][sel] / OBJECTS[0][2][2] - 1))
    print(f"facing plane: Z rel. error {err:.2e} from {OBJECTS[0][2][2]} m over {sel.sum()} px (limit {REL_TOL:g})")
    np.testing.assert_allclose(pinhole["Z"][sel], OBJECTS[0][2][2], rtol=REL_TOL)


def test_dtypes(pinhole):
    assert pinhole["id"].dtype == np.uint32
    assert pinhole["Z"].dtype == np.float32 and pinhole["normal"].shape == (HEIGHT, WIDTH, 3)


def test_thin_lens_ground_truth_uses_the_chief_ray(folder):
    """A thin lens's labels are those of a pinhole with its K (fx = s_i / pitch)."""
    loaded = load(folder, OBJECTS, model="thin_lens", name="thin")
    f, s_o, pitch = 0.012, 3.0, 6e-3 / WIDTH
    fx = f * s_o / (s_o - f) / pitch  # textbook s_i / pitch
    Kt = np.array([[fx, 0.0, (WIDTH - 1) / 2], [0.0, fx, (HEIGHT - 1) / 2], [0.0, 0.0, 1.0]])
    check(engine(loaded).ground_truth(), pinhole_reference(OBJECTS, Kt))


def test_ids_are_stable_across_loads(folder, pinhole):
    again = engine(load(folder, OBJECTS, name="again")).ground_truth()
    np.testing.assert_array_equal(again["id"], pinhole["id"])
    np.testing.assert_array_equal(again["Z"], pinhole["Z"])


def test_ids_follow_the_scene_file_order(folder, pinhole):
    """The same objects listed in another order: each keeps its place, its id becomes its new index."""
    order = [2, 0, 3, 1]
    permuted = [OBJECTS[i] for i in order]
    gt = engine(load(folder, permuted, name="permuted")).ground_truth()
    ref = pinhole_reference(permuted, K)
    m = ref["comparable"]
    np.testing.assert_array_equal(gt["id"][m], ref["id"][m])
    # same pixels, renamed: new id = 1 + position of the old object in the new order
    rename = np.zeros(len(OBJECTS) + 1, np.uint32)
    for new, old in enumerate(order):
        rename[old + 1] = new + 1
    np.testing.assert_array_equal(gt["id"], rename[pinhole["id"]])


# ------------------------------------------------------------- orthographic
METRES_PER_PIXEL = 0.02
ORTHO_CX, ORTHO_CY = 77.0, 61.5


def test_orthographic_ground_truth_matches_affine_model(folder):
    """u = X_c / m + cx, v = Y_c / m + cy; rays parallel to the axis, starting on the plane z_c = 0."""
    scene = folder / "ortho.toml"
    scene.write_text(scene_toml(OBJECTS))
    raw = {"scene": {"file": str(scene)},
           "camera": {"model": "orthographic", "width": WIDTH, "height": HEIGHT, "metres_per_pixel": METRES_PER_PIXEL,
                      "cx": ORTHO_CX, "cy": ORTHO_CY, "R": R_CAM.tolist(), "t": T_CAM.tolist()},
           "render": {"spp": 1}}
    gt = engine(validate_frame(folder / "ortho_cfg.toml", raw)).ground_truth()
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    origin = np.stack([(u - ORTHO_CX) * METRES_PER_PIXEL, (v - ORTHO_CY) * METRES_PER_PIXEL, np.zeros_like(u)], axis=-1)
    direction = np.broadcast_to([0.0, 0.0, 1.0], origin.shape)
    ref = reference(OBJECTS, origin, direction)
    ref["distance"] = ref["Z"]  # the ray starts at z_c = 0 and runs along the axis
    check(gt, ref)
    # the sphere's silhouette is the disk |(u - cx) m - X|, |(v - cy) m - Y| < r around its centre's affine image
    _, _, centre, r, _ = OBJECTS[2]
    inside = np.hypot((u - ORTHO_CX) * METRES_PER_PIXEL - centre[0], (v - ORTHO_CY) * METRES_PER_PIXEL - centre[1]) < r - OUTLINE_MARGIN_M
    assert inside.sum() > 500
    assert np.all(gt["id"][inside] == 3)
