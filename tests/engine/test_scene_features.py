"""Every feature of the scene format renders as documented (render/scene/description.py).

Small renders through the real pipeline (scene TOML -> config -> Renderer)
compared with independent references:

* shapes: analytic ray casting (plane, sphere, cylinder intersections of the
  OpenCV pixel rays ``(u - cx, v - cy, f)``) for ground-truth Z and ids, to
  1e-4 relative (Mitsuba intersects in float32, ~1e-7 relative);
  transforms: the footprint and Z of scaled and rotated objects under an
  orthographic camera, from the documented ``Rz @ Ry @ Rx`` (scipy's
  extrinsic "xyz" Euler angles) and ``scale`` then ``position``;
* lights: radiometry of a Lambertian plane of reflectance rho,
  ``L = rho / pi * E`` with ``E = I cos(theta) / r^2`` (point, spot inside its
  beam), ``E`` (directional along the normal) and ``L = rho * Le`` (a uniform
  environment over the hemisphere; constant or an envmap image of value v and
  scale s, Le = v s);
* materials: an area emitter seen directly has its radiance; a perfect
  mirror shows the emitter it faces; a dielectric sphere in front of an
  emitter transmits about ``(1 - R)^2`` of it (Fresnel ``R = ((n-1)/(n+1))^2``
  at normal incidence); in a white furnace (uniform environment of radiance
  1) a lone sphere of each material shows its directional albedo: rho for a
  diffuse one, that of Mitsuba's own BSDF plugin integrated by sampling for
  plastic and conductors, 1 for glass; a one-sided diffuse seen from behind
  is black, a two-sided one is not;
* textures: a checkerboard of ``square_m = S`` seen by an orthographic camera
  of ``m`` metres per pixel has a period of exactly ``2 S / m`` px (measured
  from sub-pixel edge positions), with colours ``color * Le``; image textures
  give the reflectance they encode (sRGB decoded by colour-science).

Monte Carlo tolerances are ``NOISE_SIGMAS`` standard errors of the mean,
estimated from the pixel-to-pixel scatter of the measured region (the
region's pixels are independent estimates of the same value), plus float32
rounding; each test also checks that the scatter itself is small, so a broken
render cannot pass by being noisy.
"""

from __future__ import annotations

import colour
import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from render.config import validate_frame
from render.io.exr import write_exr
from render.seeds import FrameSeeds
from tests.helpers import engine

#: float32 intersection and depth (see the module docstring)
Z_REL_TOL = 1e-4
#: Monte Carlo tolerance in standard errors of the mean (a 5-sigma miss is ~1e-6 likely)
NOISE_SIGMAS = 5.0
#: float32 rounding of the accumulated radiance (relative)
FLOAT_REL = 1e-5
#: rays closer than this to an object's outline are not compared (m): float32 decides them
OUTLINE_MARGIN_M = 1e-4


def identity_pose():
    """Camera frame = world frame (OpenCV: x right, y down, z forward)."""
    return {"R": np.eye(3).tolist(), "t": [0.0, 0.0, 0.0]}


def pinhole(width, height, f):
    return {"model": "pinhole", "width": width, "height": height, "fx": f, "fy": f,
            "cx": (width - 1) / 2, "cy": (height - 1) / 2, **identity_pose()}


def orthographic(width, height, m):
    return {"model": "orthographic", "width": width, "height": height, "metres_per_pixel": m,
            "cx": (width - 1) / 2, "cy": (height - 1) / 2, **identity_pose()}


def renderer(folder, name, scene_text, camera, spp=1, max_depth=2):
    scene = folder / f"{name}.toml"
    scene.write_text(scene_text)
    raw = {"scene": {"file": str(scene)}, "camera": camera, "render": {"spp": spp, "max_depth": max_depth}}
    return engine(validate_frame(folder / f"{name}_cfg.toml", raw))


def beauty(r, spp):
    counts = r.pass_counts(spp)
    return r.radiance(counts, FrameSeeds(7).mitsuba(len(counts))).astype(np.float64)


def vec(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def assert_mean(values, expected, what, max_rel_scatter):
    """Mean of independent per-pixel estimates ``values`` (N, C) equals ``expected`` (C,) within MC noise."""
    values = np.asarray(values, float).reshape(-1, np.size(expected))
    mean = values.mean(axis=0)
    sem = values.std(axis=0, ddof=1) / np.sqrt(len(values))
    expected = np.asarray(expected, float)
    # the scatter must be small, else a noisy (broken) render would pass
    assert np.all(values.std(axis=0) <= max_rel_scatter * np.abs(expected) + 1e-6), (what, values.std(axis=0))
    tol = NOISE_SIGMAS * sem + FLOAT_REL * np.abs(expected) + 1e-7
    print(f"{what}: measured {mean}, expected {expected}, tolerance {tol}")
    assert np.all(np.abs(mean - expected) <= tol), (what, mean, expected, tol)


# ====================================================================== shapes
F_PX, W1, H1 = 80.0, 96, 72
OBJ_TEXT = "v -0.3 -0.3 -0.1\nv 0.3 -0.3 0.1\nv 0.3 0.3 0.1\nv -0.3 0.3 -0.1\nf 1 2 3\nf 1 3 4\n"
PLY_TEXT = """ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element face 2
property list uchar int vertex_indices
end_header
-0.3 -0.3 -0.1
0.3 -0.3 -0.1
0.3 0.3 0.1
-0.3 0.3 0.1
3 0 1 2
3 0 2 3
"""
#: (TOML of the object, world centre of the face seen at the centre pixel, depth at pixel rays d = (x, y, 1))
SHAPES = [
    ('shape = "sphere"\nradius = 0.3\nposition = [-1.65, -0.8, 4.0]', (-1.65, -0.8)),
    ('shape = "box"\nsize = [0.6, 0.5, 0.4]\nposition = [-0.55, -0.8, 4.0]', (-0.55, -0.8)),
    ('shape = "rectangle"\nsize = [0.6, 0.4]\nposition = [0.55, -0.8, 4.0]', (0.55, -0.8)),
    ('shape = "disk"\nradius = 0.3\nposition = [1.65, -0.8, 4.0]', (1.65, -0.8)),
    # local +z (the axis) turned to world +y by -90 deg about x: spans y 0.5 .. 1.1
    ('shape = "cylinder"\nradius = 0.25\nlength = 0.6\nposition = [-1.65, 0.5, 4.0]\nrotation_deg = [-90.0, 0.0, 0.0]', (-1.65, 0.8)),
    ('shape = "mesh"\nfile = "quad.obj"\nposition = [-0.55, 0.8, 4.2]', (-0.55, 0.8)),
    ('shape = "mesh"\nfile = "quad.ply"\nposition = [0.55, 0.8, 4.2]', (0.55, 0.8)),
    ('shape = "chessboard"\ninner_corners = [3, 2]\nsquare_m = 0.1\nposition = [1.65, 0.8, 4.0]', (1.65, 0.8)),
]


def analytic_z(index, x, y):
    """Planar depth Z of object ``index`` along the pixel ray (x, y, 1) (Z = ray parameter)."""
    if index == 0:  # sphere |t d - c|^2 = r^2, near root
        c, r = np.array([-1.65, -0.8, 4.0]), 0.3
        d = np.array([x, y, 1.0])
        a, b, cc = d @ d, d @ c, c @ c - r * r
        return (b - np.sqrt(b * b - a * cc)) / a
    if index == 1:  # the box's front face z = 4 - 0.4 / 2
        return 3.8
    if index in (2, 3, 7):  # rectangle, disk, chessboard: plane z = 4
        return 4.0
    if index == 4:  # cylinder about the vertical line (x, z) = (-1.65, 4): (t x - cx)^2 + (t - cz)^2 = r^2
        cx, cz, r = -1.65, 4.0, 0.25
        a, b, cc = x * x + 1, x * cx + cz, cx * cx + cz * cz - r * r
        return (b - np.sqrt(b * b - a * cc)) / a
    if index == 5:  # obj: z = 4.2 + (X + 0.55) / 3  =>  t (1 - x / 3) = 4.2 + 0.55 / 3
        return (4.2 + 0.55 / 3) / (1 - x / 3)
    # ply: z = 4.2 + (Y - 0.8) / 3  =>  t (1 - y / 3) = 4.2 - 0.8 / 3
    return (4.2 - 0.8 / 3) / (1 - y / 3)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("features")


def test_every_shape_has_its_id_and_analytic_depth(folder):
    (folder / "quad.obj").write_text(OBJ_TEXT)
    (folder / "quad.ply").write_text(PLY_TEXT)
    text = "".join(f"\n[[objects]]\n{toml}\n" for toml, _ in SHAPES)
    gt = renderer(folder, "shapes", text, pinhole(W1, H1, F_PX)).ground_truth()
    assert set(np.unique(gt["id"]).tolist()) == set(range(len(SHAPES) + 1))
    cx, cy = (W1 - 1) / 2, (H1 - 1) / 2
    worst = 0.0
    for index, (_, (X, Y)) in enumerate(SHAPES):
        z0 = analytic_z(index, X / 4.0, Y / 4.0)
        u0, v0 = round(F_PX * X / z0 + cx), round(F_PX * Y / z0 + cy)
        for v in range(v0 - 2, v0 + 3):  # a 5 x 5 block: +-2 px = +-0.1 m, inside every face
            for u in range(u0 - 2, u0 + 3):
                x, y = (u - cx) / F_PX, (v - cy) / F_PX
                assert gt["id"][v, u] == index + 1, (index, u, v)
                z = analytic_z(index, x, y)
                worst = max(worst, abs(gt["Z"][v, u] / z - 1))
                assert gt["Z"][v, u] == pytest.approx(z, rel=Z_REL_TOL), (index, u, v)
    print(f"shapes: largest relative Z error {worst:.2e}")


# ------------------------------------------------------------ transforms
M_ORTHO, W2, H2 = 0.01, 96, 72


def test_scale_and_rotation_order(folder):
    """Per-axis scale, x-then-y-then-z fixed-axis rotation, scalar scale and a rotation's sign.

    The box (0.1 m cube scaled [2, 1, 3] -> 0.2 x 0.1 x 0.3) turned by [90, 0, 90]
    has world extents (x, y, z) = |R| (0.2, 0.1, 0.3), R = Rz(90) Rx(90) from
    scipy, i.e. (0.3, 0.2, 0.1); the other order Rx Rz would give (0.1, 0.3, 0.2).
    The disk of radius 0.08 scaled by 2 covers a circle of 0.16 m. The square
    turned +30 deg about y recedes as x grows: Z = z0 - tan(30) (X - x0).
    """
    text = """
[[objects]]
shape = "box"
size = [0.1, 0.1, 0.1]
scale = [2.0, 1.0, 3.0]
rotation_deg = [90.0, 0.0, 90.0]
position = [-0.25, 0.0, 2.0]

[[objects]]
shape = "disk"
radius = 0.08
scale = 2.0
position = [0.2, 0.1, 2.0]

[[objects]]
shape = "rectangle"
size = [0.2, 0.2]
rotation_deg = [0.0, 30.0, 0.0]
position = [0.25, -0.22, 2.0]
"""
    gt = renderer(folder, "transforms", text, orthographic(W2, H2, M_ORTHO)).ground_truth()
    v, u = np.mgrid[0:H2, 0:W2].astype(float)
    X, Y = (u - (W2 - 1) / 2) * M_ORTHO, (v - (H2 - 1) / 2) * M_ORTHO

    R = Rotation.from_euler("xyz", [90.0, 0.0, 90.0], degrees=True).as_matrix()
    half = np.abs(R) @ np.array([0.2, 0.1, 0.3]) / 2
    np.testing.assert_allclose(half, [0.15, 0.1, 0.05], atol=1e-12)  # the reference itself, as derived above
    box_clear = np.minimum(half[0] - np.abs(X + 0.25), half[1] - np.abs(Y))
    disk_clear = 0.16 - np.hypot(X - 0.2, Y - 0.1)
    c30 = np.cos(np.radians(30.0))
    rect_clear = np.minimum(0.1 * c30 - np.abs(X - 0.25), 0.1 - np.abs(Y + 0.22))
    ref = np.zeros((H2, W2), int)
    for i, clear in enumerate((box_clear, disk_clear, rect_clear), start=1):
        ref[clear > 0] = i
    comparable = np.min(np.abs([box_clear, disk_clear, rect_clear]), axis=0) > OUTLINE_MARGIN_M
    for i in (1, 2, 3):
        print(f"transforms: object {i} covers {(gt['id'] == i).sum()} px (analytic {(ref == i).sum()})")
    sel = (ref == 3) & comparable
    z_err = max(np.max(np.abs(gt["Z"][ref == 1] / (2.0 - half[2]) - 1)),
                np.max(np.abs(gt["Z"][sel] / (2.0 - np.tan(np.radians(30.0)) * (X[sel] - 0.25)) - 1)))
    print(f"transforms: largest relative Z error {z_err:.2e} (limit {Z_REL_TOL:g})")
    np.testing.assert_array_equal(gt["id"][comparable], ref[comparable])
    np.testing.assert_allclose(gt["Z"][ref == 1], 2.0 - half[2], rtol=Z_REL_TOL)
    np.testing.assert_allclose(gt["Z"][sel], 2.0 - np.tan(np.radians(30.0)) * (X[sel] - 0.25), rtol=Z_REL_TOL)


# ====================================================================== lights
W3, H3, F3 = 64, 48, 60.0
RHO = np.array([0.2, 0.5, 0.8])
PLANE_Z = 2.0
#: the central 8 x 8 pixels: all well inside any beam and the plane
CENTRE = (slice(H3 // 2 - 4, H3 // 2 + 4), slice(W3 // 2 - 4, W3 // 2 + 4))


def plane_scene(light_toml):
    # 6 m square at 2 m facing the camera (local +z turned to -z): it fills the view
    return f"""
[[objects]]
shape = "rectangle"
size = [6.0, 6.0]
position = [0.0, 0.0, {PLANE_Z}]
rotation_deg = [180.0, 0.0, 0.0]
material = {{ type = "diffuse", color = {vec(RHO)} }}

[[lights]]
{light_toml}
"""


def cos3_at_centre(sub=32):
    """Pixel average of cos^3(theta) over the central pixels: E = I cos(theta) / r^2 with r = Z / cos(theta).

    Averaged over a sub x sub grid of midpoints inside each pixel (the box
    filter): the average is ~7e-5 below the value at the pixel centre here.
    """
    v, u = np.mgrid[CENTRE[0], CENTRE[1]].astype(float)
    off = (np.arange(sub) + 0.5) / sub - 0.5
    x = (u[..., None, None] + off[None, None, None, :] - (W3 - 1) / 2) / F3
    y = (v[..., None, None] + off[None, None, :, None] - (H3 - 1) / 2) / F3
    return ((1 + x * x + y * y) ** -1.5).mean(axis=(-2, -1))


LIGHT_SPP = 64
LIGHTS = {
    # a light at the camera centre: every plane point sees it at cos(theta) of its pixel ray
    "point": ('type = "point"\nposition = [0.0, 0.0, 0.0]\nintensity = [3.0, 3.0, 3.0]', RHO / np.pi * 3.0 / PLANE_Z**2, True),
    "spot": ('type = "spot"\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 2.0]\nintensity = [3.0, 3.0, 3.0]\n'
             'cutoff_deg = 20.0\nbeam_width_deg = 10.0', RHO / np.pi * 3.0 / PLANE_Z**2, True),
    "directional": ('type = "directional"\ndirection = [0.0, 0.0, 1.0]\nirradiance = [2.0, 2.0, 2.0]', RHO * 2.0 / np.pi, False),
    "constant": ('type = "constant"\nradiance = [1.5, 1.5, 1.5]', RHO * 1.5, False),
    # 0.7 x scale 2 = 1.4
    "envmap": ('type = "envmap"\nfile = "env.exr"\nscale = 2.0', RHO * 0.7 * 2.0, False),
}


@pytest.mark.parametrize("kind", list(LIGHTS))
def test_light_radiometry(folder, kind):
    toml, expected, inverse_square = LIGHTS[kind]
    if kind == "envmap":
        write_exr(folder / "env.exr", {c: np.full((16, 32), 0.7, np.float32) for c in "RGB"})
    img = beauty(renderer(folder, f"light_{kind}", plane_scene(toml), pinhole(W3, H3, F3), LIGHT_SPP), LIGHT_SPP)
    assert np.all(np.isfinite(img)) and img.min() >= 0
    values = img[CENTRE]
    if inverse_square:
        values = values / cos3_at_centre()[..., None]
    # the environment lights are sampled at random (scatter a few %), the others are exact
    assert_mean(values, expected, kind, max_rel_scatter=0.05 if kind in ("constant", "envmap") else 1e-3)


def test_spot_light_is_dark_outside_its_cutoff(folder):
    """Beyond cutoff_deg the spot gives nothing: a spot at 2 m with a 5 deg cutoff lights r < 2 tan(5) = 0.175 m."""
    toml = 'type = "spot"\nposition = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 2.0]\nintensity = [3.0, 3.0, 3.0]\ncutoff_deg = 5.0'
    img = beauty(renderer(folder, "spot_cutoff", plane_scene(toml), pinhole(W3, H3, F3), 4), 4)
    v, u = np.mgrid[0:H3, 0:W3].astype(float)
    angle = np.degrees(np.arctan(np.hypot(u - (W3 - 1) / 2, v - (H3 - 1) / 2) / F3))
    assert np.all(img[angle > 5.5] == 0)  # 0.5 deg ~ half a pixel's width here (1 px = 0.95 deg)
    assert img[angle < 1.0].min() > 0


# =================================================================== materials
W4, H4, F4 = 96, 72, 80.0
LE_FRONT = np.array([1.0, 2.0, 3.0])  # emitter behind the objects, facing the camera
LE_BACK = np.array([3.0, 2.0, 0.5])  # emitter behind the camera, facing the objects
IOR = 1.5
MATERIALS = [
    '{ type = "diffuse", color = [0.5, 0.4, 0.3] }',
    '{ type = "plastic", color = [0.2, 0.6, 0.3], ior = 1.6 }',
    '{ type = "conductor", metal = "Au" }',
    '{ type = "rough_conductor", metal = "Cu", roughness = 0.3 }',
    '{ type = "diffuse", color = [0.5, 0.5, 0.5], two_sided = true }',
]


@pytest.fixture(scope="module")
def materials(folder):
    """Two black-bodied emitters facing each other at z = 6 and z = -1 (behind the camera), a
    dielectric sphere and a perfect mirror in front, and a row of small spheres of every material."""
    text = f"""
[[objects]]
name = "front_emitter"
shape = "rectangle"
size = [20.0, 20.0]
position = [0.0, 0.0, 6.0]
rotation_deg = [180.0, 0.0, 0.0]
material = {{ type = "diffuse", color = [0.0, 0.0, 0.0] }}
emitter = {{ radiance = {vec(LE_FRONT)} }}

[[objects]]
name = "back_emitter"
shape = "rectangle"
size = [20.0, 20.0]
position = [0.0, 0.0, -1.0]
material = {{ type = "diffuse", color = [0.0, 0.0, 0.0] }}
emitter = {{ radiance = {vec(LE_BACK)} }}

[[objects]]
name = "glass"
shape = "sphere"
radius = 0.4
position = [-0.8, -0.5, 3.0]
material = {{ type = "dielectric", ior = {IOR} }}

[[objects]]
name = "mirror"
shape = "rectangle"
size = [0.8, 0.8]
position = [0.8, -0.5, 3.0]
rotation_deg = [180.0, 0.0, 0.0]
material = {{ type = "conductor", metal = "none" }}
"""
    for i, mat in enumerate(MATERIALS):
        text += f"""
[[objects]]
shape = "sphere"
radius = 0.2
position = [{-1.2 + 0.6 * i!r}, 0.7, 3.0]
material = {mat}
"""
    # depth 3: camera -> glass -> glass -> emitter
    r = renderer(folder, "materials", text, pinhole(W4, H4, F4), spp=64, max_depth=3)
    return beauty(r, 64), r.ground_truth()


def pixel_of(X, Y, Z):
    return round(F4 * Y / Z + (H4 - 1) / 2), round(F4 * X / Z + (W4 - 1) / 2)


# a white furnace: one sphere of each material alone in a uniform environment of radiance 1
FURNACE_PX, FURNACE_M = 24, 0.1  # orthographic 24 x 24 px of 0.1 m: the unit sphere is 20 px across
FURNACE_SPP = 64
#: the BSDFs as Mitsuba 3's documentation writes them (plugin and parameter names), for the reference
FURNACE_BSDFS = [
    {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.4, 0.3]}},
    {"type": "plastic", "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.6, 0.3]}, "int_ior": 1.6},
    {"type": "conductor", "material": "Au"},
    {"type": "roughconductor", "material": "Cu", "alpha": 0.3, "distribution": "ggx"},
    {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}},
]
#: pixels compared: the view ray within 60 deg of the normal, all 3 x 3 neighbours on the sphere
FURNACE_MIN_COS = 0.5


def directional_albedo(bsdf_dict, cos_theta, samples=1 << 16):
    """Mean BSDF sample weight (f cos / pdf) at each incidence cosine: the reflectance of a convex
    object in a furnace of radiance 1. Mitsuba's BSDF plugin evaluated on its own (no scene, camera or
    integrator), (len(cos), 3), and the standard error of each value."""
    import drjit as dr

    from render.engine.setup import start

    mi = start()
    bsdf = mi.load_dict(bsdf_dict)
    c = np.repeat(np.asarray(cos_theta, float), samples)
    si = dr.zeros(mi.SurfaceInteraction3f, c.size)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    si.wi = mi.Vector3f(mi.Float(np.sqrt(1.0 - c * c)), 0.0, mi.Float(c))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, c.size)
    _, w = bsdf.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    w = np.asarray(w, np.float64).reshape(3, len(cos_theta), samples)
    return w.mean(axis=2).T, (w.std(axis=2) / np.sqrt(samples)).T


@pytest.fixture(scope="module")
def furnace(folder):
    """Per material: the render of a lone unit sphere in a uniform environment, and its ground truth."""
    out = []
    for i, mat in enumerate(MATERIALS + ['{ type = "dielectric", ior = 1.5 }']):
        text = f"""
[[objects]]
shape = "sphere"
radius = 1.0
position = [0.0, 0.0, 3.0]
material = {mat}

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""
        # a glass sphere needs the paths through it and out again (and a few inner reflections)
        r = renderer(folder, f"furnace_{i}", text, orthographic(FURNACE_PX, FURNACE_PX, FURNACE_M), spp=FURNACE_SPP,
                     max_depth=12 if "dielectric" in mat else 2)
        out.append((beauty(r, FURNACE_SPP), r.ground_truth()))
    return out


def furnace_pixels(gt, sub=8):
    """Pixels deep inside the sphere's image, and the cosines between the view ray (+z) and the normal
    at sub x sub points of each (the film's box filter averages over them), (N, sub^2).

    Orthographic camera, identity pose: the point of pixel (u, v) is x = (u - c) m, y = (v - c) m on
    the plane of the unit sphere's centre, where the normal's z is -sqrt(1 - x^2 - y^2).
    """
    ids = np.pad(gt["id"], 1)
    inner = np.all([ids[1 + dv:FURNACE_PX + 1 + dv, 1 + du:FURNACE_PX + 1 + du] == 1 for dv in (-1, 0, 1) for du in (-1, 0, 1)], axis=0)
    v, u = np.mgrid[0:FURNACE_PX, 0:FURNACE_PX].astype(float)
    c = (FURNACE_PX - 1) / 2
    sel = inner & (1.0 - ((u - c) ** 2 + (v - c) ** 2) * FURNACE_M**2 >= FURNACE_MIN_COS**2)
    off = (np.arange(sub) + 0.5) / sub - 0.5
    x = (u[sel][:, None, None] + off[None, None, :] - c) * FURNACE_M
    y = (v[sel][:, None, None] + off[None, :, None] - c) * FURNACE_M
    cos = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, 1.0)).reshape(sel.sum(), -1)
    assert np.allclose(-gt["normal"][sel][:, 2], np.sqrt(1.0 - ((u[sel] - c) ** 2 + (v[sel] - c) ** 2) * FURNACE_M**2), atol=1e-4)
    return sel, cos


@pytest.mark.parametrize("index", range(len(MATERIALS) + 1), ids=["diffuse", "plastic", "gold", "rough_copper", "two_sided", "glass"])
def test_every_material_in_a_white_furnace(furnace, index):
    """A convex object in a uniform environment of radiance 1 shows its directional albedo.

    One bounce: every reflected ray leaves to the environment, so a pixel sees
    ``integral f cos dw`` at its view angle. References: the reflectance rho
    for a diffuse material (also two-sided, seen from outside), for the others
    the albedo of Mitsuba's own BSDF plugin integrated by sampling
    (:func:`directional_albedo`: no scene, camera or integrator involved),
    tabulated over the cosines of the sphere's analytic normals and averaged
    over each pixel's footprint, as the box filter does; a lossless
    dielectric returns all of it: 1. Cross-checks of the tabulated values, by hand: gold at normal
    incidence (0.967, 0.802, 0.324) is Fresnel's ((n-1)^2 + k^2) / ((n+1)^2 + k^2)
    with gold's n, k at 650, 550, 450 nm; plastic's R0 + rho (1 - R0),
    R0 = (0.6 / 2.6)^2, is (0.243, 0.621, 0.337) against (0.243, 0.622, 0.338).
    Tolerance: the Monte Carlo noise of the render (5 standard errors of the
    pixel mean) plus 5 standard errors of the tabulated albedo and the
    largest residual of the curve fitted through the table.
    """
    img, gt = furnace[index]
    sel, cos = furnace_pixels(gt)
    assert sel.sum() > 150  # ~235 px of the 20 px disk within 60 deg
    if index == 5:
        albedo, albedo_se = np.ones((len(cos), 3)), np.zeros((len(cos), 3))
    elif FURNACE_BSDFS[index]["type"] == "diffuse":
        albedo = np.broadcast_to(FURNACE_BSDFS[index]["reflectance"]["value"], (len(cos), 3))
        albedo_se = np.zeros((len(cos), 3))
    else:
        nodes = np.linspace(cos.min(), 1.0, 17)
        table, table_se = directional_albedo(FURNACE_BSDFS[index], nodes, samples=1 << 18)
        # a smooth curve through the table (quartic least squares: no interpolation bias where it bends)
        fits = [np.polynomial.Polynomial.fit(nodes, table[:, c], 4) for c in range(3)]
        albedo = np.stack([fit(cos).mean(axis=1) for fit in fits], axis=1)  # the mean over the pixel's footprint
        residual = np.max([np.abs(fit(nodes) - table[:, c]) for c, fit in enumerate(fits)], axis=1)
        albedo_se = np.broadcast_to(table_se.max(axis=0) + residual / 5.0, (len(cos), 3))
    ratio = img[sel] / albedo
    what = ["diffuse", "plastic", "gold", "rough copper", "two-sided diffuse", "glass"][index]
    extra = 5.0 * (albedo_se / albedo).max()
    mean = ratio.mean(axis=0)
    sem = ratio.std(axis=0, ddof=1) / np.sqrt(len(ratio))
    tol = NOISE_SIGMAS * sem + extra + FLOAT_REL
    print(f"furnace, {what}: rendered / albedo = {mean} over {sel.sum()} px (expected 1, tolerance {tol})")
    assert np.all(ratio.std(axis=0) < 0.5)  # a noisy (broken) render must not pass on its noise
    assert np.all(np.abs(mean - 1.0) <= tol), (what, mean, tol)


def test_the_furnace_tells_the_materials_apart(furnace):
    """Negative control: each material's albedo is far outside the others' tolerance (a material
    mapped to the wrong Mitsuba plugin or parameters would fail the test above)."""
    means = []
    for img, gt in furnace[:4]:
        sel, _ = furnace_pixels(gt)
        means.append(img[sel].mean(axis=0))
    gaps = [np.abs(a / b - 1).max() for i, a in enumerate(means) for b in means[:i]]
    assert min(gaps) > 0.1


def test_area_emitter_seen_directly_has_its_radiance(materials):
    img, gt = materials
    ids = np.pad(gt["id"], 1)
    # pixels whose 3 x 3 neighbourhood is all emitter: no other object inside the pixel
    inner = np.all([ids[1 + dv:H4 + 1 + dv, 1 + du:W4 + 1 + du] == 1 for dv in (-1, 0, 1) for du in (-1, 0, 1)], axis=0)
    assert inner.sum() > 1000
    print(f"emitter: largest relative error {np.max(np.abs(img[inner] / LE_FRONT - 1)):.2e} over {inner.sum()} px")
    np.testing.assert_allclose(img[inner], np.broadcast_to(LE_FRONT, img[inner].shape), rtol=FLOAT_REL)


def test_mirror_reflects_the_emitter_it_faces(materials):
    """A perfect mirror facing the camera sends the pixel rays back to the emitter behind the camera."""
    img, gt = materials
    v, u = pixel_of(0.8, -0.5, 3.0)
    block = img[v - 3:v + 4, u - 3:u + 4]
    assert np.all(gt["id"][v - 3:v + 4, u - 3:u + 4] == 4)
    np.testing.assert_allclose(block.reshape(-1, 3), np.broadcast_to(LE_BACK, (49, 3)), rtol=FLOAT_REL)


def test_dielectric_sphere_transmits_the_emitter_behind_it(materials):
    """Near the centre of the glass sphere: (1 - R)^2 LE_FRONT through it plus R LE_BACK reflected,
    R = ((n - 1) / (n + 1))^2 = 0.04 at normal incidence; paths reflected inside the sphere need depth > 3."""
    img, gt = materials
    v, u = pixel_of(-0.8, -0.5, 3.0)
    assert np.all(gt["id"][v - 1:v + 2, u - 1:u + 2] == 3)
    R = ((IOR - 1) / (IOR + 1)) ** 2
    expected = (1 - R) ** 2 * LE_FRONT + R * LE_BACK
    # the central 3 x 3 px see the sphere within ~4 deg of normal incidence, where
    # Fresnel's R rises by < 1e-3 (relative); the rest is Monte Carlo (the BSDF
    # picks reflection or refraction at random: binomial scatter ~25 % per pixel)
    assert_mean(img[v - 1:v + 2, u - 1:u + 2], expected, "dielectric", max_rel_scatter=0.5)


# ==================================================================== textures
W5, H5, M5 = 96, 72, 0.01
LE_TEX = 2.0
SQUARE_M = 0.043
C0, C1 = np.array([0.1, 0.2, 0.3]), np.array([0.7, 0.6, 0.5])
PNG_RGB = np.array([128, 64, 200])
EXR_RGB = np.array([0.3, 0.6, 0.9])
BACK_RHO = np.array([0.4, 0.5, 0.6])
#: bottom row of 0.15 m squares at these x (m), y = 0.2 m
TILE_X = [-0.4, -0.2, 0.0, 0.2, 0.4]


@pytest.fixture(scope="module")
def textures(folder):
    Image.fromarray(np.broadcast_to(PNG_RGB.astype(np.uint8), (8, 8, 3)).copy()).save(folder / "tex.png")
    write_exr(folder / "tex.exr", {c: np.full((8, 8), EXR_RGB[i], np.float32) for i, c in enumerate("RGB")})
    facing = "rotation_deg = [180.0, 0.0, 0.0]"  # local +z towards the camera
    tiles = [
        ('{ type = "diffuse", color = { type = "image", file = "tex.png", encoding = "srgb" } }', facing),
        ('{ type = "diffuse", color = { type = "image", file = "tex.png", encoding = "linear" } }', facing),
        ('{ type = "diffuse", color = { type = "image", file = "tex.exr", encoding = "linear" } }', facing),
        # seen from behind (local +z away from the camera)
        (f'{{ type = "diffuse", color = {vec(BACK_RHO)}, two_sided = true }}', ""),
        (f'{{ type = "diffuse", color = {vec(BACK_RHO)} }}', ""),
    ]
    text = f"""
[[objects]]
shape = "rectangle"
size = [1.2, 0.3]
position = [0.0, -0.2, 2.0]
{facing}
material = {{ type = "diffuse", color = {{ type = "checkerboard", square_m = {SQUARE_M}, color0 = {vec(C0)}, color1 = {vec(C1)} }} }}

[[lights]]
type = "constant"
radiance = [{LE_TEX}, {LE_TEX}, {LE_TEX}]
"""
    for x, (mat, rot) in zip(TILE_X, tiles):
        text += f'\n[[objects]]\nshape = "rectangle"\nsize = [0.15, 0.15]\nposition = [{x}, 0.2, 2.0]\n{rot}\nmaterial = {mat}\n'
    r = renderer(folder, "textures", text, orthographic(W5, H5, M5), spp=64, max_depth=2)
    return beauty(r, 64), r.ground_truth()


def edge_positions(f):
    """Sub-pixel edge positions (px, pixel centres at integers) of a two-level profile ``f`` in [0, 1].

    A box-filtered pixel's value is the fraction of it covered by colour 1, so
    over a window from pure colour a to pure colour b the sum of the other
    colour's fractions is exactly the distance from the window's start to the
    edge: no interpolation error, only the Monte Carlo noise of the fractions.
    """
    crossings = np.flatnonzero(np.diff(f > 0.5)) + 0.5  # between pixel u and u + 1
    edges = []
    for k in range(1, len(crossings) - 1):
        a = int(np.ceil((crossings[k - 1] + crossings[k]) / 2))
        b = int(np.floor((crossings[k] + crossings[k + 1]) / 2))
        rising = f[b] > f[a]
        left = (1 - f[a:b + 1]) if rising else f[a:b + 1]
        edges.append(a - 0.5 + left.sum())
    return np.array(edges)


def test_checkerboard_period_and_colours(textures):
    """Squares of SQUARE_M on the object: the orthographic image's period is 2 S / m px, colours = color * Le."""
    img, gt = textures
    rows = [v for v in range(H5) if np.all(gt["id"][v] == 1)]
    assert len(rows) > 20
    f = (img[rows, :, 0] / LE_TEX - C0[0]) / (C1[0] - C0[0])
    # rows whose pixels straddle no horizontal edge: most pixels pure (f ~ 0 or 1)
    pure = np.mean((f < 0.02) | (f > 0.98), axis=1)
    best = np.argsort(pure)[-4:]
    expected_half = SQUARE_M / M5  # 4.3 px between edges
    for i in best:
        e = edge_positions(f[i])
        assert len(e) > 15
        k = np.arange(len(e))
        slope, _ = np.polyfit(k, e, 1)
        resid = e - np.polyval([slope, 0], k) - np.mean(e - slope * k)
        print(f"checkerboard row {rows[i]}: period {2 * slope:.4f} px (expected {2 * expected_half:.4f}),"
              f" edge residual rms {resid.std():.4f} px")
        # the edges' Monte Carlo scatter (~0.01 px, the fractions' noise at 64 spp)
        # over ~20 edges gives a slope error < 1e-3 px; 0.01 px allows 10x that
        assert abs(slope - expected_half) < 0.01
        assert resid.std() < 0.05
    # pure pixels of both colours have colour * Le (lit by the whole hemisphere of the constant environment)
    for colour_value, sel in ((C0, f < 0.02), (C1, f > 0.98)):
        values = img[rows][sel]
        assert len(values) > 100
        assert_mean(values, colour_value * LE_TEX, f"checkerboard {colour_value}", max_rel_scatter=0.05)


@pytest.mark.parametrize("tile", ["png_srgb", "png_linear", "exr_linear", "two_sided_back", "one_sided_back"])
def test_image_textures_and_sidedness(textures, tile):
    img, gt = textures
    index = ["png_srgb", "png_linear", "exr_linear", "two_sided_back", "one_sided_back"].index(tile)
    v, u = round(0.2 / M5 + (H5 - 1) / 2), round(TILE_X[index] / M5 + (W5 - 1) / 2)
    block = img[v - 4:v + 5, u - 4:u + 5]  # 0.09 m inside the 0.15 m tile
    assert np.all(gt["id"][v - 4:v + 5, u - 4:u + 5] == index + 2)
    rho = {
        "png_srgb": colour.cctf_decoding(PNG_RGB / 255.0, function="sRGB"),
        "png_linear": PNG_RGB / 255.0,
        "exr_linear": EXR_RGB,
        "two_sided_back": BACK_RHO,
        "one_sided_back": np.zeros(3),
    }[tile]
    if tile == "one_sided_back":  # a one-sided BSDF is black from behind
        assert np.all(block == 0)
        return
    assert_mean(block, rho * LE_TEX, tile, max_rel_scatter=0.05)
