"""Normal and bump maps: the cosine law, the tangent-space convention, the scales (render.engine.materials).

A diffuse quad (reflectance rho) lit by a directional light of irradiance E
(W m^-2 on a surface facing it) has radiance ``L = rho / pi * E * cos(a)``,
``a`` the angle between the shading normal and the direction to the light
(Lambert). With a constant normal map the whole quad has one shading normal,
and Mitsuba's ``direct`` integrator evaluates a delta light exactly: every
sample of every pixel is the same number, so the measured ratios are exact
to float32 rounding and the 1 % the issue allows is a wide margin.

Mitsuba 3.9.1's ``normalmap`` and ``bumpmap`` multiply the BSDF by the
microfacet shadowing term of Estevez et al. (Ray Tracing Gems, 2019, ch. 12),
``G = 2 / (1 + sqrt(1 + alpha2 tan^2(theta_o)))`` with
``alpha2 = min(tan^2(theta_n) / 8, 1)``, ``theta_n`` the perturbed normal's
and ``theta_o`` the light's angle from the geometric normal: 1 for light
along the normal; expected values at oblique light include it.

The convention (glTF/OpenGL, docs/scene.md#normal-maps): red +x along +u,
green +y towards the top of the image, blue out of the surface. DirectX maps
store green towards the bottom: the same texels would tilt the other way, so
the lit-side tests below tell the two apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from render.engine.materials import with_bump_map, with_normal_map
from render.engine.scene_builder import MIRRORED_UV_SHAPES, build_dict
from render.scene.asset_data import Texture
from render.scene.loader import load_scene
from tests.engine.material_scenes import mi, quad, render

RHO, E = 0.5, 1.0
#: float32 rounding of a radiance through Mitsuba's frame algebra (relative)
FLOAT_REL = 1e-5
TILT = math.radians(30.0)


def _estevez(theta_n: float, theta_o: float) -> float:
    """The shadowing term of the module docstring."""
    alpha2 = min(math.tan(theta_n) ** 2 / 8.0, 1.0)
    return 2.0 / (1.0 + math.sqrt(1.0 + alpha2 * math.tan(theta_o) ** 2))


def _normal_texels(n) -> Texture:
    """A 4 x 4 float32 normal map whose every texel encodes the unit vector ``n`` (tangent space)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    return Texture(np.broadcast_to(((n + 1.0) / 2.0).astype(np.float32), (4, 4, 3)).copy(), source="constant normal")


def _light(towards) -> dict:
    """A directional light shining from the unit direction ``towards`` (pointing at the light)."""
    d = -np.asarray(towards, float) / np.linalg.norm(towards)
    return {"sun": {"type": "directional", "direction": d.tolist(), "irradiance": {"type": "rgb", "value": [E] * 3}}}


def _radiance(bsdf: dict, towards) -> float:
    img = render(quad(bsdf), size=8, spp=1, lights=_light(towards))
    assert np.ptp(img) <= FLOAT_REL * img.max()  # one shading normal: one radiance everywhere
    return float(img.mean())


DIFFUSE = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [RHO] * 3}}
HEAD_ON = (0.0, 0.0, 1.0)


def test_flat_normal_map_changes_nothing():
    flat = _radiance(with_normal_map(DIFFUSE, _normal_texels([0, 0, 1])), HEAD_ON)
    assert flat == pytest.approx(RHO / math.pi * E, rel=FLOAT_REL)
    assert flat == pytest.approx(_radiance(DIFFUSE, HEAD_ON), rel=FLOAT_REL)


def test_thirty_degree_tilt_follows_the_cosine_law():
    tilted = [math.sin(TILT), 0.0, math.cos(TILT)]
    ratio = _radiance(with_normal_map(DIFFUSE, _normal_texels(tilted)), HEAD_ON) / _radiance(DIFFUSE, HEAD_ON)
    assert ratio == pytest.approx(math.cos(TILT), rel=0.01)
    assert ratio == pytest.approx(math.cos(TILT), rel=FLOAT_REL)  # and in fact exactly


@pytest.mark.parametrize("axis, name", [(0, "red +x along +u (+x on the quad)"), (1, "green +y to the image top (+y on the quad)")])
def test_the_tilt_faces_the_documented_side(axis, name):
    """Tilt 30 deg along ``axis`` of tangent space; light 30 deg off the normal on that side, then the other.

    On the tilted side the light is along the shading normal (cos 0 = 1), on
    the other 60 deg from it (cos 60 = 0.5): ratio 2 (the shadowing term is
    the same for both). A DirectX map (green down) gives 0.5 for green.
    """
    n = [0.0, 0.0, math.cos(TILT)]
    n[axis] = math.sin(TILT)
    bsdf = with_normal_map(DIFFUSE, _normal_texels(n))
    side = np.zeros(3)
    side[axis] = math.sin(TILT)
    side[2] = math.cos(TILT)
    opposite = side * [-1, -1, 1]
    lit, other = _radiance(bsdf, side), _radiance(bsdf, opposite)
    g = _estevez(TILT, TILT)
    assert lit == pytest.approx(RHO / math.pi * E * math.cos(0.0) * g, rel=FLOAT_REL), name
    assert other == pytest.approx(RHO / math.pi * E * math.cos(2 * TILT) * g, rel=FLOAT_REL), name
    assert lit / other == pytest.approx(2.0, rel=0.01), name


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_normal_scale_multiplies_x_and_y_as_gltf_says(scale):
    """glTF: ``n = normalize((2 t - 1) * (scale, scale, 1))``: a 30 deg tilt becomes ``atan(scale tan 30)``."""
    tilted = [math.sin(TILT), 0.0, math.cos(TILT)]
    ratio = _radiance(with_normal_map(DIFFUSE, _normal_texels(tilted), scale), HEAD_ON) / _radiance(DIFFUSE, HEAD_ON)
    assert ratio == pytest.approx(math.cos(math.atan(scale * math.tan(TILT))), rel=FLOAT_REL)


def test_bump_ramp_tilts_by_arctan_of_scale_times_slope():
    """A height ramp h = u (texel j holds (j + 0.5) / W: bilinear filtering is exactly linear between centres).

    The quad is 2 m wide, so h rises by 1 over 2 m: slope 0.5 per metre;
    Mitsuba displaces the surface by ``scale * h`` metres along the normal,
    a surface rising towards +x whose normal tilts towards -x by
    ``atan(scale * 0.5)``. Compared away from the outer half texels (clamped:
    no slope there).
    """
    w, scale_m = 16, 0.8
    ramp = ((np.arange(w) + 0.5) / w).astype(np.float32)
    tex = Texture(np.broadcast_to(ramp[None, :, None], (4, w, 1)).copy(), wrap_u="clamp", wrap_v="clamp")
    bsdf = with_bump_map(DIFFUSE, tex, scale_m)
    tilt = math.atan(scale_m * 0.5)

    def interior(towards):
        img = render(quad(bsdf), size=w, spp=1, lights=_light(towards))[:, 1:-1]
        assert np.ptp(img) <= 1e-4 * img.max()  # float32 slopes from texel differences
        return float(img.mean())

    flat = _radiance(DIFFUSE, HEAD_ON)
    assert interior(HEAD_ON) / flat == pytest.approx(math.cos(tilt), rel=1e-4)
    g = _estevez(tilt, tilt)
    towards_normal = [-math.sin(tilt), 0.0, math.cos(tilt)]
    assert interior(towards_normal) == pytest.approx(RHO / math.pi * E * g, rel=1e-4)
    assert interior([math.sin(tilt), 0.0, math.cos(tilt)]) == pytest.approx(RHO / math.pi * E * math.cos(2 * tilt) * g, rel=1e-4)


@pytest.mark.parametrize("kind, shape", [("rectangle", "rectangle"), ("disk", "disk"), ("cylinder", "cylinder"),
                                         ("sphere", "sphere"), ("cube", "box")])
def test_which_built_in_shapes_lay_images_mirrored(kind, shape):
    """``n x dp/du`` (normalmap's +y) along +dp/dv, i.e. towards the image's bottom row: the shapes whose maps get green negated."""
    scene = mi.load_dict({"type": "scene", "s": {"type": kind}})
    rng = np.random.default_rng(0)
    d = rng.normal(size=(256, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f((-4 * d + 0.2 * rng.normal(size=(256, 3))).T), mi.Vector3f(d.T)))
    hit = np.array(si.is_valid())
    n, du, dv = (np.array(v).T[hit] for v in (si.sh_frame.n, si.dp_du, si.dp_dv))
    along_v = np.einsum("ij,ij->i", np.cross(n, du), dv) > 0
    assert hit.sum() > 100
    assert along_v.all() if shape in MIRRORED_UV_SHAPES else not along_v.any()


def test_toml_normal_map_on_a_rectangle_tilts_towards_the_image_top(tmp_path):
    """The scene route (diffuse + ``normal_map`` PNG) on Mitsuba's rectangle, whose uv lay images mirrored.

    Where the image's top row and left column lie on the rectangle is
    measured here from a colour image that marks them; the map (8-bit, 30 deg
    up the image) must tilt the normal towards the top row. Expected from the
    decoded bytes, glTF's ``normalize(2 t - 1)``, with x along +u (away from
    the left column) and y towards the top row: lit along that normal, then
    from its mirror image about the geometric normal, the ratio is
    ``1 / cos`` of the angle between the two (the shadowing term is equal).
    A green-down (DirectX) reading would make the second light the brighter.
    """
    n = np.array([0.0, math.sin(TILT), math.cos(TILT)])
    texel = np.round((n + 1.0) / 2.0 * 255.0).astype(np.uint8)
    Image.fromarray(np.broadcast_to(texel, (4, 4, 3)).copy()).save(tmp_path / "n.png")
    marks = np.zeros((4, 4, 3), np.uint8)
    marks[0, :, 0] = 255  # top row red
    marks[:, 0, 1] = 255  # left column green
    Image.fromarray(marks).save(tmp_path / "marks.png")
    (tmp_path / "scene.toml").write_text(f"""
[[objects]]
shape = "rectangle"
size = [2.0, 2.0]
material = {{ type = "diffuse", color = {{ type = "image", file = "marks.png", encoding = "linear" }} }}
[[objects]]
shape = "rectangle"
size = [2.0, 2.0]
material = {{ type = "diffuse", color = [{RHO}, {RHO}, {RHO}], normal_map = {{ file = "n.png" }} }}
""")
    objects = build_dict(load_scene(tmp_path / "scene.toml"))
    seen = render(objects["obj1"], size=4, spp=1, lights={"env": {"type": "constant"}}, integrator="path")
    # render rows run from world +y down, columns from -x to +x
    top_y = 1.0 if seen[0, :, 0].mean() > seen[-1, :, 0].mean() else -1.0
    u_x = 1.0 if seen[:, 0, 1].mean() > seen[:, -1, 1].mean() else -1.0
    d = 2.0 * texel / 255.0 - 1.0
    d /= np.linalg.norm(d)
    normal = np.array([u_x * d[0], top_y * d[1], d[2]])
    mirrored = normal * [-1, -1, 1]

    def radiance(towards):
        return float(render(objects["obj2"], size=4, spp=1, lights=_light(towards)).mean())

    assert radiance(normal) / radiance(mirrored) == pytest.approx(1.0 / np.dot(normal, mirrored), rel=FLOAT_REL)
    assert top_y == -1.0  # Mitsuba's rectangle: v = 0, the image's first row, at local y = -1 (why it is mirrored)
