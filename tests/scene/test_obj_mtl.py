"""OBJ + MTL assets (render.scene.obj_mtl).

References: trimesh's own OBJ reader (an independent parser) for the
geometry, texture coordinates and normals; the MTL specification (Wavefront,
Paul Bourke's copy) for map options; Blender's OBJ importer
(``obj_import_mtl.cc``, ``set_bsdf_socket_values``) for the material
mapping, its formulas evaluated here by hand at values where they are exact.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from render.scene.asset_data import AssetError
from render.scene.obj_mtl import read_obj

# two materials, a quad, a pentagon, relative (negative) indices, a group without normals
OBJ = """mtllib box.mtl
o body
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v 0 2 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.25
vn 0 0 -1
vn 0 0 1
usemtl red
f 1/1/1 4/4/1 5/5/1 3/3/1 2/2/1
f 6/1/2 7/2/2 8/3/2 9/4/2
usemtl blue
f -9/1 -8/2 -2/3 -1/4
f 2/1 3/2 8/3 7/4
"""
MTL = """newmtl red
Kd 0.8 0.1 0.1
Ks 0.25 0.5 0.75
Ns 250
illum 2
newmtl blue
Kd 0.1 0.2 0.9
map_Kd -s 2 1 1 -o 0.5 0.25 0 tex.png
"""


def _png(path, data, mode=None):
    Image.fromarray(data, mode).save(path)


@pytest.fixture
def box(tmp_path):
    (tmp_path / "box.obj").write_text(OBJ)
    (tmp_path / "box.mtl").write_text(MTL)
    rng = np.random.default_rng(1)
    _png(tmp_path / "tex.png", rng.integers(0, 256, (6, 8, 3), dtype=np.uint8))
    return tmp_path / "box.obj"


def _areas(positions, faces):
    p = positions[faces]
    return np.sort(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1))


def test_geometry_matches_trimesh(box):
    asset = read_obj(box, "cm")
    ref = trimesh.load(box, process=False)  # a Scene: one mesh per material
    assert sorted(ref.geometry) == ["blue", "red"]
    by_material = {asset.materials[p.material].name: p for p in asset.parts}
    assert [p.name for p in asset.parts] == ["body.0", "body.1"] and {p.node for p in asset.parts} == {"body"}
    for name, mesh in ref.geometry.items():
        part = by_material[name]
        # both read the same decimal text into float64: equal to rounding of the cm -> m scale (1e-15)
        assert len(part.faces) == len(mesh.faces)
        np.testing.assert_allclose(_areas(part.positions, part.faces), _areas(mesh.vertices * 0.01, mesh.faces), rtol=1e-12)
        # the (position, uv) pairs are the same set; trimesh keeps OBJ's v-up coordinates, the Asset glTF's
        ours = np.unique(np.round(np.hstack([part.positions * 100, part.uv0 * [1, -1] + [0, 1]]), 12), axis=0)
        theirs = np.unique(np.round(np.hstack([mesh.vertices, mesh.visual.uv]), 12), axis=0)
        np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_allclose(asset.bounds(), np.array([[-1, -1, -1], [1, 2, 1]]) * 0.01, rtol=1e-12)
    red = by_material["red"]
    assert red.normals is not None and by_material["blue"].normals is None  # blue's corners have no vn
    z = red.positions[:, 2]
    np.testing.assert_array_equal(red.normals[:, 2], np.where(z < 0, -1.0, 1.0))
    # fan triangulation keeps the polygon's winding: every red triangle faces its vn (counter-clockwise from the front)
    p = red.positions[red.faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.einsum("ij,ij->i", n, red.normals[red.faces[:, 0]]) > 0).all()


def test_uv_convention_and_map_transform(box):
    asset = read_obj(box, "m")
    blue = next(p for p in asset.parts if asset.materials[p.material].name == "blue")
    # vt 0.5 0.25 is a quarter up from the image's bottom row: 0.75 down from the top in the Asset
    red = next(p for p in asset.parts if asset.materials[p.material].name == "red")
    assert any(np.allclose(uv, [0.5, 0.75]) for uv in red.uv0)
    tex = asset.materials[blue.material].base_color
    rng = np.random.default_rng(1)
    np.testing.assert_array_equal(tex.data, rng.integers(0, 256, (6, 8, 3), dtype=np.uint8))  # row 0 = top, as stored
    assert tex.encoding == "srgb" and tex.data.dtype == np.uint8
    # MTL: the map is looked up at s * (u, v) + o in OBJ's coordinates (v up); the same point in glTF's (v down)
    for u, v in [(0.0, 0.0), (0.3, 0.7), (1.0, 1.0)]:
        obj_t = np.array([2.0 * u + 0.5, 1.0 * v + 0.25])
        np.testing.assert_allclose((tex.uv_transform @ [u, 1 - v, 1])[:2], [obj_t[0], 1 - obj_t[1]], atol=1e-15)


def test_blender_material_mapping(tmp_path):
    grey = np.full((4, 4), 128, np.uint8)
    _png(tmp_path / "h.png", grey)
    normal = np.zeros((4, 4, 3), np.uint8)
    normal[...] = (128, 128, 255)
    _png(tmp_path / "n.png", normal)
    rgba = np.zeros((4, 4, 4), np.uint8)
    rgba[..., 3] = np.arange(16, dtype=np.uint8).reshape(4, 4) * 16
    _png(tmp_path / "a.png", rgba)
    _png(tmp_path / "e.png", np.full((2, 2, 3), 200, np.uint8))
    (tmp_path / "m.mtl").write_text(
        "newmtl shiny\nKa 0.6 0.6 0.6\nKs 1 1 1\nNs 1000\nillum 3\nd 0.25\nKe 2 0 0\n"
        "newmtl matte\nKa 1 1 1\nNs 90\nillum 1\nTr 0.5\n"
        "newmtl pbr\nNs 10\nPr 0.3\nPm 0.9\nPs 0.2\nPc 0.4\nPcr 0.25\naniso 0.5\nmap_Pr -imfchan r a.png\nmap_d a.png\n"
        "map_Bump -bm 0.5 h.png\nmap_Ke e.png\n"
        "newmtl glass\nTf 1 1 1\nNi 1.33\nillum 7\n"
        "newmtl notglass\nTf 1 1 1\nNi 1.33\nillum 2\nmap_Bump -bm 2 n.png\nnorm -bm 0.7 n.png\n"
        "newmtl normals\nmap_Bump -bm 2 n.png\nmap_d h.png\n")
    body = "".join(f"usemtl {m}\nf 1 2 3\n" for m in ("shiny", "matte", "pbr", "glass", "notglass", "normals"))
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n" + body)
    m = {mat.name: mat for mat in read_obj(tmp_path / "m.obj", "cm").materials}
    # Blender: specular = mean(Ks); roughness = 1 - sqrt(Ns / 1000); metallic = mean(Ka) for illum 3..8, else 0
    assert (m["shiny"].specular, m["shiny"].roughness, m["shiny"].metallic) == (1.0, 0.0, 0.6)
    assert m["shiny"].opacity == 0.25 and m["shiny"].emission == (2.0, 0.0, 0.0)
    assert m["matte"].metallic == 0.0 and m["matte"].specular == 0.0 and m["matte"].opacity == 0.5
    assert m["matte"].roughness == pytest.approx(0.7)  # 1 - sqrt(90 / 1000) = 1 - 0.3
    pbr = m["pbr"]
    assert (pbr.metallic, pbr.sheen, pbr.clearcoat, pbr.clearcoat_gloss, pbr.anisotropic) == (0.9, 0.2, 0.4, 0.75, 0.5)
    assert pbr.roughness.channels == 1 and not pbr.roughness.data.any()  # map_Pr -imfchan r: a.png's red, all 0
    np.testing.assert_array_equal(pbr.opacity.data[..., 0], rgba[..., 3])  # map_d: the alpha channel
    np.testing.assert_array_equal(pbr.bump_map.data[..., 0], grey)  # a grey map_Bump is a height map
    assert pbr.bump_scale == pytest.approx(0.5 * 0.01) and pbr.normal_map is None
    assert pbr.emission.encoding == "srgb" and pbr.emission.channels == 3
    assert m["glass"].spec_trans == 1.0 and m["glass"].eta == 1.33
    assert m["notglass"].spec_trans == 0.0 and m["notglass"].eta is None
    assert m["notglass"].normal_scale == 0.7 and m["notglass"].bump_map is None  # norm wins; map_Bump not a 2nd normal map
    # Blender's exporter writes normal maps as map_Bump: a bluish image is taken as one
    assert m["normals"].normal_map.encoding == "linear" and m["normals"].normal_scale == 2.0
    np.testing.assert_array_equal(m["normals"].normal_map.data, normal)
    np.testing.assert_array_equal(m["normals"].opacity.data[..., 0], grey)  # map_d of a grey image: its grey value


def _bad(tmp_path, obj, mtl=None, files=None):
    (tmp_path / "x.obj").write_text(obj)
    if mtl is not None:
        (tmp_path / "x.mtl").write_text(mtl)
    for name, data in (files or {}).items():
        (tmp_path / name).write_bytes(data)
    with pytest.raises(AssetError) as e:
        read_obj(tmp_path / "x.obj", "m")
    assert "\n" not in str(e.value)
    return e.value


TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\n"


def test_bad_files(tmp_path):
    e = _bad(tmp_path, "mtllib x.mtl\n" + TRI + "usemtl a\nf 1 2 3\n", "newmtl a\nmap_Kd gone.png\n")
    assert "x.mtl map_Kd 'gone.png': no such file" in e.args[0]
    assert "mtllib 'y.mtl': no such file" in _bad(tmp_path, "mtllib y.mtl\n" + TRI + "f 1 2 3\n").args[0]
    assert "usemtl 'b': no such material in x.mtl" in _bad(tmp_path, "mtllib x.mtl\n" + TRI + "usemtl b\nf 1 2 3\n", "newmtl a\n").args[0]
    assert "refers to v 4" in _bad(tmp_path, TRI + "f 1 2 4\n").args[0]
    assert "refers to v -4" in _bad(tmp_path, TRI + "f -1 -2 -4\n").args[0]
    assert "refers to vt 2" in _bad(tmp_path, TRI + "f 1/1 2/2 3/1\n").args[0]
    assert "not finite" in _bad(tmp_path, TRI + "v nan 0 0\nf 1 2 4\n").args[0]
    assert "zero extent" in _bad(tmp_path, "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n").args[0]
    png = (tmp_path / "ok.png")
    _png(png, np.zeros((8, 8, 3), np.uint8))
    mtl = "newmtl a\nmap_Kd broken.png\n"
    use = "mtllib x.mtl\n" + TRI + "usemtl a\nf 1/1 2/1 3/1\n"
    assert "not an image file" in _bad(tmp_path, use, mtl, {"broken.png": b"\x89PNG not really"}).args[0]
    assert "corrupt or truncated" in _bad(tmp_path, use, mtl, {"broken.png": png.read_bytes()[:60]}).args[0]
    assert "'Ns' needs numbers" in _bad(tmp_path, use, "newmtl a\nNs shiny\n").args[0]
    with pytest.raises(AssetError) as e:
        read_obj(tmp_path / "x.obj", "inch")
    assert str(e.value) == "units: must be one of m, cm, mm (got 'inch')"
