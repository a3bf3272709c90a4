"""A Mitsuba XML scene is accepted as is, with our camera in place of its sensor.

``tests/data/two_spheres.xml`` is an ordinary Mitsuba 3 scene with its own
perspective sensor (fov 70 deg from (4, 3, 4)), integrator, a shared BSDF
by reference, an unnamed shape, an area light, a point light and a mesh
found by a path relative to the file (tests/data/tetra.obj). Loaded
through a config with our pinhole camera:

* ground truth is that of *our* camera: ids and Z at the pixel centres match
  analytic ray casting of the file's shapes (floor, two spheres, lamp) with
  our K, R, t (Z to 1e-4 relative, the acceptance tolerance of ground
  truth); ids follow the file's shape order (1 floor, 2 left_ball, 3 the
  unnamed sphere, 4 lamp);
* the beauty image equals, within Monte Carlo noise, what Mitsuba renders
  from the same file loaded by its own XML loader with the sensor replaced
  by a built-in ``perspective`` equivalent to our camera: so no shape,
  material or light is lost when the scene is rebuilt around our sensor.
  Statistic: per 4 x 4 block and channel z = sum(d) / sqrt(sum(v)) from
  k = 4 renders per side (d difference of the means, v the per-pixel
  sample variances / k; see tests/test_builtin_equivalence.py); accepted
  at mean z^2 <= 1.4 and max |z| <= 6 (t-like with >= 6 degrees of freedom
  where one pixel dominates a block; the mean of ~260 values of z^2 has a
  standard deviation of ~0.09, so 1.4 is > 4 sigma). Measured with three
  other seed sets: mean z^2 0.88-1.13, max |z| <= 3.0. Without the point
  light the same statistic is far off (mean z^2 ~ 2500)
  (checked below), so the comparison can fail.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from render.engine.setup import start
from tests.helpers import ROOT, block_z, engine

XML = ROOT / "tests" / "data" / "two_spheres.xml"
WIDTH, HEIGHT = 64, 48
FX = 45.0
SPP = 64
RENDERS = 4
BLOCK = 4
MAX_MEAN_Z2, MAX_ABS_Z = 1.4, 6.0
SEEDS = [int(s) for s in np.random.SeedSequence(31337).generate_state(3 * RENDERS)]
REL_TOL = 1e-4
OUTLINE_MARGIN_M = 1e-4
# camera at (0, 1, 3.5) looking along -z, pitched 5 degrees down: R = Rx(5 deg) diag(1, -1, -1)
R_CAM = cv2.Rodrigues(np.array([math.radians(5.0), 0.0, 0.0]))[0] @ np.diag([1.0, -1.0, -1.0])
C_CAM = np.array([0.0, 1.0, 3.5])
#: the file's shapes, in file order: ("plane", centre, unit normal, half sizes along world x/z) or ("sphere", centre, r)
SHAPES = [("plane", np.array([0.0, 0.0, 0.0]), 2.0), ("sphere", np.array([-0.6, 0.4, 0.0]), 0.4),
          ("sphere", np.array([0.6, 0.3, 0.2]), 0.3), ("plane", np.array([0.0, 1.8, 0.0]), 0.3)]


def load():
    raw = {"scene": {"file": str(XML)},
           "camera": {"model": "pinhole", "width": WIDTH, "height": HEIGHT, "fx": FX,
                      "R": R_CAM.tolist(), "t": (-R_CAM @ C_CAM).tolist()},
           "render": {"spp": SPP, "max_depth": 4, "sampler": "independent"}}
    return validate_frame(XML.parent / "xml_scene.toml", raw)


@pytest.fixture(scope="module")
def renderer():
    return engine(load())


def reference_labels():
    """Analytic id and Z per pixel centre; mask of pixels away from every outline."""
    K = np.array([[FX, 0.0, (WIDTH - 1) / 2], [0.0, FX, (HEIGHT - 1) / 2], [0.0, 0.0, 1.0]])
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    d_c = np.linalg.solve(K, np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3).T).T  # z = 1
    d_w = d_c @ R_CAM  # R^T d_c
    ts, clear = [], []
    for kind, centre, size in SHAPES:
        if kind == "plane":  # horizontal squares y = centre.y, |x|, |z| <= size
            t = (centre[1] - C_CAM[1]) / d_w[:, 1]
            X = C_CAM + t[:, None] * d_w
            c = np.minimum(size - np.abs(X[:, 0] - centre[0]), size - np.abs(X[:, 2] - centre[2]))
        else:
            oc = C_CAM - centre
            a, b = (d_w * d_w).sum(1), d_w @ oc
            t = (-b - np.sqrt(np.maximum(b * b - a * (oc @ oc - size**2), 0.0))) / a
            c = size - np.sqrt(np.maximum(oc @ oc - b * b / a, 0.0))
        ts.append(np.where((c > 0) & (t > 0), t, np.inf))
        clear.append(np.abs(c))
    ts = np.array(ts)
    t = ts.min(0)
    ids = np.where(np.isfinite(t), ts.argmin(0) + 1, 0)
    return ids.reshape(HEIGHT, WIDTH), t.reshape(HEIGHT, WIDTH), (np.min(clear, 0) > OUTLINE_MARGIN_M).reshape(HEIGHT, WIDTH)


def test_object_names_in_file_order(renderer):
    assert renderer.object_names == ["floor", "left_ball", "shape_3", "lamp", "hidden_mesh"]


def test_file_resolver_is_left_as_it_was(renderer):
    """The XML's folder is searched for its own load only (the resolver is process-wide)."""
    assert str(XML.parent) not in str(start("llvm_ad_rgb").file_resolver())


def test_ground_truth_is_that_of_our_camera(renderer):
    gt = renderer.ground_truth()
    ids, Z, comparable = reference_labels()
    assert comparable.mean() > 0.99
    assert set(np.unique(ids[comparable])) == {0, 1, 2, 3, 4}
    hit = comparable & (ids > 0)
    print(f"XML scene: {int(np.sum(gt['id'][comparable] != ids[comparable]))} wrong ids (limit 0), "
          f"Z rel. error {np.max(np.abs(gt['Z'][hit] / Z[hit] - 1)):.2e} over {hit.sum()} px (limit {REL_TOL:g})")
    np.testing.assert_array_equal(gt["id"][comparable], ids[comparable])
    np.testing.assert_allclose(gt["Z"][hit], Z[hit], rtol=REL_TOL)
    assert np.all(np.isposinf(gt["Z"][comparable & (ids == 0)]))


def mitsuba_own_load(drop_point_light=False):
    """The XML loaded by Mitsuba itself, its sensor swapped for a built-in perspective equal to our camera."""
    mi = start("llvm_ad_rgb")
    root = ET.parse(XML).getroot()
    root.remove(root.find("sensor"))
    if drop_point_light:
        root.remove(root.find("emitter"))
    fov = math.degrees(2 * math.atan(WIDTH / 2 / FX))
    origin, target, up = C_CAM, C_CAM + R_CAM[2], -R_CAM[1]  # Mitsuba's camera y is up
    sensor = ET.fromstring(f"""
    <sensor type="perspective">
        <float name="fov" value="{fov!r}"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="{', '.join(map(repr, origin.tolist()))}" target="{', '.join(map(repr, target.tolist()))}"
                    up="{', '.join(map(repr, up.tolist()))}"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="{SPP}"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="{WIDTH}"/><integer name="height" value="{HEIGHT}"/>
            <rfilter type="box"/><string name="pixel_format" value="rgb"/>
        </film>
    </sensor>""")
    root.append(sensor)
    saved = mi.FileResolver(mi.file_resolver())
    mi.file_resolver().prepend(str(XML.parent))  # for the mesh's relative path
    try:
        scene = mi.load_string(ET.tostring(root, encoding="unicode"))
    finally:
        mi.set_file_resolver(saved)
    return [np.asarray(mi.render(scene, spp=SPP, seed=s), np.float64) for s in SEEDS[RENDERS:2 * RENDERS]]


@pytest.fixture(scope="module")
def ours(renderer):
    return [renderer.radiance([SPP], [s]).astype(np.float64) for s in SEEDS[:RENDERS]]


def test_beauty_equals_mitsubas_own_loading(ours):
    z = block_z(ours, mitsuba_own_load(), BLOCK)
    print(f"vs Mitsuba's own loading: mean z^2 {np.mean(z**2):.3f} (limit {MAX_MEAN_Z2}), max |z| {z.max():.2f} (limit {MAX_ABS_Z})")
    assert np.mean(z**2) <= MAX_MEAN_Z2 and z.max() <= MAX_ABS_Z, (np.mean(z**2), z.max())


def test_comparison_would_notice_a_lost_light(ours):
    z = block_z(ours, mitsuba_own_load(drop_point_light=True), BLOCK)
    print(f"light dropped: mean z^2 {np.mean(z**2):.3f}, max |z| {z.max():.2f} (must exceed {MAX_MEAN_Z2} or {MAX_ABS_Z})")
    assert np.mean(z**2) > MAX_MEAN_Z2 or z.max() > MAX_ABS_Z
