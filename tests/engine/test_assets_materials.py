"""A glTF material through the importer renders exactly as the same material set up by hand in Mitsuba.

The glTF quad has a base colour texture (sRGB), a packed
metallic-roughness texture (G roughness, B metallic) and a normal map,
lit by a point light. Our route: the scene TOML -> ``read_asset`` ->
``build_dict`` (:mod:`render.engine.asset_builder`,
:mod:`render.engine.materials`). The reference is written here with
Mitsuba's own plugins from the texel arrays: a ``principled`` BSDF whose
``base_color`` is the PNG's bytes as an sRGB bitmap, ``roughness`` and
``metallic`` the G and B channels as raw one-channel bitmaps, inside a
``normalmap`` of the normal texels, on an ``mi.Mesh`` of the same
vertices and glTF texture coordinates (Mitsuba reads v = 0 at the top row:
test_assets.py shows it), in a ``shapegroup`` placed by an ``instance``.
Both scenes are rendered with the same sensor, integrator, sampler and
seed on one thread, so the mapping is exact when the images are equal to
float rounding (rtol 1e-6; any mapping difference, a factor, a channel, a
decoding, changes pixels by percent).
"""

from __future__ import annotations

import numpy as np

from render.engine.setup import start
from render.scene.loader import load_scene
from tests.helpers import write
from tests.scene.gltf_builder import Builder, quad

rng = np.random.default_rng(5)
BASE = rng.integers(0, 256, (4, 4, 3), dtype=np.uint8)
MR = rng.integers(0, 256, (4, 4, 3), dtype=np.uint8)
NORMAL = np.clip(np.stack([rng.integers(90, 166, (4, 4)), rng.integers(90, 166, (4, 4)), np.full((4, 4), 230)], axis=2), 0, 255).astype(np.uint8)
LIGHT = {"type": "point", "position": [0.3, 0.4, 1.0], "intensity": {"type": "rgb", "value": [2.0, 2.0, 2.0]}}


def sensor(mi):
    return {"type": "perspective", "fov": 60.0, "to_world": mi.ScalarTransform4f().look_at(origin=[0.1, -0.2, 1.1], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": 32, "height": 24, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": 16}}


def by_hand(mi, positions, faces, uv):
    def bitmap(data, srgb, raw):
        bm = mi.Bitmap(np.ascontiguousarray(data))
        bm.set_srgb_gamma(srgb)
        return {"type": "bitmap", "bitmap": bm, "raw": raw}

    principled = {"type": "principled", "base_color": bitmap(BASE, True, False), "roughness": bitmap(MR[:, :, 1:2], False, True),
                  "metallic": bitmap(MR[:, :, 2:3], False, True), "specular": 0.5}
    bsdf = mi.load_dict({"type": "normalmap", "normalmap": bitmap(NORMAL, False, True), "bsdf": principled})
    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh("quad", len(positions), len(faces), props, has_vertex_normals=True, has_vertex_texcoords=True)
    p = mi.traverse(mesh)
    p["vertex_positions"] = mi.Float(positions.astype(np.float32).ravel())
    p["faces"] = mi.UInt32(faces.astype(np.uint32).ravel())
    p["vertex_normals"] = mi.Float(np.tile([0.0, 0.0, 1.0], len(positions)).astype(np.float32))
    p["vertex_texcoords"] = mi.Float(uv.astype(np.float32).ravel())
    p.update()
    group = mi.load_dict({"type": "shapegroup", "quad": mesh})
    return {"type": "scene", "group": group, "obj1": {"type": "instance", "shape": group}, "light": LIGHT}


def test_imported_material_equals_mitsubas_principled_by_hand(tmp_path):
    mi = start("llvm_ad_rgb", 1)
    from render.engine.scene_builder import build_dict

    positions, faces, uv = quad()
    b = Builder()
    mat = b.material(pbrMetallicRoughness={"baseColorTexture": {"index": b.image(BASE)}, "metallicRoughnessTexture": {"index": b.image(MR)}},
                     normalTexture={"index": b.image(NORMAL)})
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv, NORMAL=np.array([[0, 0, 1]] * 4, np.float32)))
    b.save(tmp_path / "q.glb")
    write(tmp_path / "scene.toml", '[[objects]]\nshape = "asset"\nfile = "q.glb"\n'
          '[[lights]]\ntype = "point"\nposition = [0.3, 0.4, 1.0]\nintensity = [2.0, 2.0, 2.0]\n')
    ours = build_dict(load_scene(tmp_path / "scene.toml"))
    images = []
    for d in (ours, by_hand(mi, positions, faces, uv)):
        d.update(sensor=sensor(mi), integrator={"type": "path", "max_depth": 4})
        images.append(np.asarray(mi.render(mi.load_dict(d, optimize=False), seed=7), np.float64))
    assert images[1].mean() > 0.01 and np.ptp(images[1]) > 0.05  # lit and textured
    np.testing.assert_allclose(images[0], images[1], rtol=1e-6, atol=1e-7)
