"""The glTF reader (render.scene.gltf) on files written by pygltflib: buffers, node tree, primitives, attributes, materials.

References are the glTF 2.0 specification's own definitions, written out
in the tests (strip and fan orders, normalised integers, the default
material), colour-science's sRGB decoding, hashlib, and files that carry
the same data in another form (GLB, external .bin, data URI; an indexed
and a non-indexed mesh).
"""

from __future__ import annotations

import hashlib

import colour
import numpy as np
import pygltflib as pg
import pytest

from render.scene.asset_data import AssetError, Texture
from render.scene.asset_import import read_asset
from render.scene.gltf import read_gltf
from tests.scene.gltf_builder import Builder, box, quad


def one_box(**node) -> Builder:
    b = Builder()
    positions, faces = box()
    b.node(name="n", mesh=b.mesh(positions, faces), **node)
    return b


@pytest.mark.parametrize("buffer", ["glb", "external", "datauri"])
def test_every_buffer_kind_gives_the_same_arrays(buffer, tmp_path):
    b = one_box(translation=[1.0, 2.0, 3.0])
    a = read_gltf(b.save(tmp_path / ("a.glb" if buffer == "glb" else "a.gltf"), buffer))
    positions, faces = box()
    np.testing.assert_array_equal(a.parts[0].faces, faces)
    np.testing.assert_allclose(a.parts[0].positions, positions + [1.0, 2.0, 3.0], atol=1e-7)


def test_read_asset_hashes_and_caches(tmp_path):
    path = one_box().save(tmp_path / "a.glb")
    a = read_asset(path)
    assert a.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert read_asset(path) is a  # read once


def test_strip_and_fan_become_the_specs_triangles(tmp_path):
    """glTF 2.0 spec 3.7.2.1: strip triangle i = (p_i, p_i+1, p_i+2), odd ones (p_i+1, p_i, p_i+2) to keep the winding; fan = (p_i+1, p_i+2, p_0)."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0], [1, 2, 0]], np.float32)
    b = Builder()
    b.node(name="strip", mesh=b.mesh(pts, mode=pg.TRIANGLE_STRIP))
    b.node(name="fan", mesh=b.mesh(pts, mode=pg.TRIANGLE_FAN))
    b.node(name="lines", mesh=b.mesh(pts, mode=pg.LINES))  # skipped
    a = read_gltf(b.save(tmp_path / "a.glb"))
    assert [p.name for p in a.parts] == ["strip", "fan"]
    np.testing.assert_array_equal(a.parts[0].faces, [[0, 1, 2], [2, 1, 3], [2, 3, 4], [4, 3, 5]])
    np.testing.assert_array_equal(a.parts[1].faces, [[1, 2, 0], [2, 3, 0], [3, 4, 0], [4, 5, 0]])
    # every strip triangle counter-clockwise seen from +z, as the first one
    p = a.parts[0].positions[a.parts[0].faces]
    assert np.all(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0)


def test_normalised_integer_attributes(tmp_path):
    """Spec 3.11: unsigned c / (2^n - 1); signed max(c / (2^(n-1) - 1), -1)."""
    positions, faces, _ = quad()
    uv = np.array([[0, 65535], [65535, 65535], [65535, 0], [0, 32768]], np.uint16)
    colors = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [51, 102, 153, 0]], np.uint8)
    normals = np.array([[0, 0, 127]] * 3 + [[0, -128, 0]], np.int8)
    b = Builder()
    b.node(name="q", mesh=b.mesh(positions, faces, TEXCOORD_0=uv, COLOR_0=colors, NORMAL=normals))
    part = read_gltf(b.save(tmp_path / "a.glb")).parts[0]
    np.testing.assert_allclose(part.uv0[3], [0.0, 32768 / 65535])
    np.testing.assert_allclose(part.colors[3], [0.2, 0.4, 0.6])
    np.testing.assert_allclose(part.normals[3], [0.0, -1.0, 0.0])


def test_sparse_accessor_substitutes_its_values(tmp_path):
    b = one_box()
    moved = np.array([[5.0, 6.0, 7.0]], np.float32)
    idx_view = b._view(np.array([2], np.uint16).tobytes())
    val_view = b._view(moved.tobytes())
    b.g.accessors[0].sparse = pg.Sparse(count=1, indices=pg.AccessorSparseIndices(bufferView=idx_view, componentType=pg.UNSIGNED_SHORT),
                                        values=pg.AccessorSparseValues(bufferView=val_view))
    b.g.accessors[0].max = None
    b.g.accessors[0].min = None
    part = read_gltf(b.save(tmp_path / "a.glb")).parts[0]
    expected = box()[0].astype(np.float64)
    expected[2] = moved[0]
    np.testing.assert_allclose(part.positions, expected)


def test_mirror_node_flips_winding_and_tangent_handedness(tmp_path):
    positions, faces, uv = quad()
    tangents = np.array([[1, 0, 0, 1]] * 4, np.float32)
    b = Builder()
    mesh = b.mesh(positions, faces, TEXCOORD_0=uv, NORMAL=np.array([[0, 0, 1]] * 4, np.float32), TANGENT=tangents)
    b.node(name="m", mesh=mesh, scale=[-1.0, 1.0, 1.0])
    part = read_gltf(b.save(tmp_path / "a.glb")).parts[0]
    np.testing.assert_array_equal(part.faces, faces[:, [0, 2, 1]])
    p = part.positions[part.faces]
    np.testing.assert_allclose(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] / np.abs(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2]), 1.0)
    np.testing.assert_allclose(part.tangents, [[-1, 0, 0, -1]] * 4)


def test_generated_tangents_follow_u_and_the_image_top(tmp_path):
    """A quad facing +z with u along +x and v down the image: T = +x, and B = w N x T = +y (the image's top)."""
    positions, faces, uv = quad()
    b = Builder()
    mat = b.material(normalTexture={"index": b.image(np.full((2, 2, 3), [128, 128, 255], np.uint8)), "scale": 0.5})
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv, NORMAL=np.array([[0, 0, 1]] * 4, np.float32)))
    a = read_gltf(b.save(tmp_path / "a.glb"))
    np.testing.assert_allclose(a.parts[0].tangents, [[1, 0, 0, 1]] * 4, atol=1e-12)
    assert a.materials[0].normal_scale == 0.5 and a.materials[0].normal_map.encoding == "linear"


def test_generated_tangents_are_made_once_when_first_read(tmp_path):
    """Tangents a file lacks are made when read (the renderer reads none), once, and are vertex_tangents of the part's arrays."""
    from render.scene.gltf import vertex_tangents

    positions, faces, uv = quad()
    b = Builder()
    mat = b.material(normalTexture={"index": b.image(np.full((2, 2, 3), [128, 128, 255], np.uint8))})
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv, NORMAL=np.array([[0, 0, 1]] * 4, np.float32)))
    part = read_gltf(b.save(tmp_path / "a.glb")).parts[0]
    assert "_tangents" in vars(part) and not isinstance(vars(part)["_tangents"], np.ndarray)  # not made yet
    first = part.tangents
    assert part.tangents is first
    np.testing.assert_array_equal(first, vertex_tangents(part.positions, part.normals, part.uv0, part.faces))


def srgb(c):
    return colour.cctf_decoding(np.asarray(c, float) / 255.0, function="sRGB")


def textured(tmp_path, image, **material) -> "object":
    positions, faces, uv = quad()
    b = Builder()
    tex = b.image(image, sampler={"magFilter": 9728, "wrapS": 33071, "wrapT": 33648})
    for key in list(material):
        material[key] = _fill(material[key], tex)
    mat = b.material(**material)
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv))
    return read_gltf(b.save(tmp_path / "a.glb")).materials[0]


def _fill(value, tex):
    if isinstance(value, dict):
        return {k: tex if v == "TEX" and k == "index" else _fill(v, tex) for k, v in value.items()}
    return {"index": tex} if value == "TEX" else value


IMAGE = np.array([[[10, 100, 200, 255], [250, 20, 40, 100]], [[0, 0, 0, 200], [255, 255, 255, 0]]], np.uint8)


def test_base_colour_texture_kept_as_srgb_bytes_when_the_factor_is_one(tmp_path):
    mat = textured(tmp_path, IMAGE, pbrMetallicRoughness={"baseColorTexture": "TEX"})
    tex = mat.base_color
    assert isinstance(tex, Texture) and tex.encoding == "srgb" and tex.data.dtype == np.uint8
    np.testing.assert_array_equal(tex.data, IMAGE[:, :, :3])
    assert (tex.filter, tex.wrap_u, tex.wrap_v) == ("nearest", "clamp", "mirror")


def test_base_colour_factor_times_decoded_texture(tmp_path):
    factor = [0.5, 0.25, 1.0, 1.0]
    mat = textured(tmp_path, IMAGE, pbrMetallicRoughness={"baseColorTexture": "TEX", "baseColorFactor": factor})
    assert mat.base_color.encoding == "linear"
    np.testing.assert_allclose(mat.base_color.data, srgb(IMAGE[:, :, :3]) * factor[:3], rtol=1e-6)


def test_metallic_roughness_split_into_channels(tmp_path):
    mat = textured(tmp_path, IMAGE, pbrMetallicRoughness={"metallicRoughnessTexture": "TEX", "roughnessFactor": 0.5})
    np.testing.assert_allclose(mat.roughness.data[:, :, 0], IMAGE[:, :, 1] / 255.0 * 0.5, rtol=1e-6)  # G
    np.testing.assert_array_equal(mat.metallic.data[:, :, 0], IMAGE[:, :, 2])  # B, factor 1: bytes kept
    assert mat.metallic.channels == 1 and mat.metallic.encoding == "linear"


def test_alpha_mask_is_thresholded_and_blend_is_opacity(tmp_path):
    mask = textured(tmp_path, IMAGE, alphaMode="MASK", alphaCutoff=0.5, pbrMetallicRoughness={"baseColorTexture": "TEX"})
    np.testing.assert_array_equal(mask.opacity.data[:, :, 0], (IMAGE[:, :, 3] / 255.0 >= 0.5).astype(float))
    blend = textured(tmp_path, IMAGE, alphaMode="BLEND", pbrMetallicRoughness={"baseColorTexture": "TEX", "baseColorFactor": [1, 1, 1, 0.5]})
    np.testing.assert_allclose(blend.opacity.data[:, :, 0], IMAGE[:, :, 3] / 255.0 * 0.5, rtol=1e-6)


def test_emission_factor_texture_and_strength(tmp_path):
    mat = textured(tmp_path, IMAGE, emissiveTexture="TEX", emissiveFactor=[1.0, 0.5, 0.25],
                   extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}})
    np.testing.assert_allclose(mat.emission.data, srgb(IMAGE[:, :, :3]) * [4.0, 2.0, 1.0], rtol=1e-6)


def test_texture_transform_and_texcoord_override(tmp_path):
    mat = textured(tmp_path, IMAGE, pbrMetallicRoughness={"baseColorTexture": {
        "index": "TEX", "extensions": {"KHR_texture_transform": {"offset": [0.5, 0.0], "rotation": np.pi / 2, "scale": [2.0, 3.0], "texCoord": 1}}}})
    c, s = 0.0, 1.0
    expected = np.array([[1, 0, 0.5], [0, 1, 0], [0, 0, 1]]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([2.0, 3.0, 1.0])
    np.testing.assert_allclose(mat.base_color.uv_transform, expected, atol=1e-12)
    assert mat.base_color.texcoord == 1


def test_default_material_is_the_specs(tmp_path):
    """Spec 3.9.6: no material: every property at its default (white, metallic 1, roughness 1)."""
    mat = read_gltf(one_box().save(tmp_path / "a.glb")).materials[0]
    assert (mat.base_color, mat.metallic, mat.roughness, mat.emission, mat.double_sided) == ((1.0, 1.0, 1.0), 1.0, 1.0, None, False)


def test_material_extensions_map_onto_principled(tmp_path):
    b = one_box()
    b.g.materials.append(pg.Material(doubleSided=True, extensions={
        "KHR_materials_transmission": {"transmissionFactor": 0.7}, "KHR_materials_ior": {"ior": 1.33},
        "KHR_materials_clearcoat": {"clearcoatFactor": 0.4, "clearcoatRoughnessFactor": 0.1}}))
    b.g.meshes[0].primitives[0].material = 0
    mat = read_gltf(b.save(tmp_path / "a.glb")).materials[0]
    assert (mat.spec_trans, mat.eta, mat.clearcoat, mat.clearcoat_gloss, mat.double_sided) == (0.7, 1.33, 0.4, 0.9, True)


def test_specular_factor_gives_principled_specular(tmp_path):
    """F0 = ((ior - 1) / (ior + 1))^2 x specularFactor; Mitsuba's principled F0 = 0.08 specular."""
    b = one_box()
    b.g.materials.append(pg.Material(extensions={"KHR_materials_specular": {"specularFactor": 0.5}}))
    b.g.meshes[0].primitives[0].material = 0
    mat = read_gltf(b.save(tmp_path / "a.glb")).materials[0]
    assert mat.eta is None and mat.specular == pytest.approx(0.04 * 0.5 / 0.08)


def test_node_names_and_parts(tmp_path):
    b = Builder()
    positions, faces = box()
    m = b.mesh(positions, faces)
    root = b.node(name="base", mesh=m)
    b.node(parent=root, name="base", mesh=m, translation=[2.0, 0.0, 0.0])  # a repeated name
    b.node(parent=root, mesh=m, translation=[0.0, 2.0, 0.0])  # none
    a = read_gltf(b.save(tmp_path / "a.glb"))
    assert [p.node for p in a.parts] == ["base", "base#1", "node_2"]
    np.testing.assert_allclose(a.parts[1].node_to_asset[:3, 3], [2.0, 0.0, 0.0])


def test_glb_with_only_units_m(tmp_path):
    path = one_box().save(tmp_path / "a.glb")
    with pytest.raises(AssetError, match="units"):
        read_gltf(path, units="mm")


@pytest.mark.parametrize("where", ["file", "datauri"])
def test_images_by_uri(where, tmp_path):
    """An image in a file next to the .gltf (a URI with an escaped space) or in a data URI decodes as the bufferView one does."""
    import base64
    import json

    from tests.scene.gltf_builder import png_bytes

    path = tmp_path / "a.gltf"
    positions, faces, uv = quad()
    b = Builder()
    mat = b.material(pbrMetallicRoughness={"baseColorTexture": {"index": b.image(IMAGE[:, :, :3])}})
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv))
    b.save(path, "external")
    doc = json.loads(path.read_text())
    if where == "file":
        (tmp_path / "my tex.png").write_bytes(png_bytes(IMAGE[:, :, :3]))
        doc["images"][0] = {"uri": "my%20tex.png"}
    else:
        doc["images"][0] = {"uri": "data:image/png;base64," + base64.b64encode(png_bytes(IMAGE[:, :, :3])).decode()}
    path.write_text(json.dumps(doc))
    np.testing.assert_array_equal(read_gltf(path).materials[0].base_color.data, IMAGE[:, :, :3])


def _png_kinds() -> dict:
    """PNG files of every colour type the reader meets, as bytes (Pillow's writer; imagecodecs' for 16-bit RGB)."""
    import io

    import imagecodecs
    from PIL import Image

    rgb = np.random.default_rng(3).integers(0, 256, (37, 23, 3), np.uint8)
    rgba = np.dstack([rgb, rgb[:, :, :1] ^ 0x5A])

    def save(img, **kw) -> bytes:
        buf = io.BytesIO()
        img.save(buf, format="PNG", **kw)
        return buf.getvalue()

    return {"rgb": save(Image.fromarray(rgb)), "rgba": save(Image.fromarray(rgba)),
            "rgb_colour_key": save(Image.fromarray(rgb), transparency=tuple(int(c) for c in rgb[0, 0])),
            "interlaced": save(Image.fromarray(rgba), interlace=1), "palette": save(Image.fromarray(rgb).quantize(7)),
            "grey": save(Image.fromarray(rgb[:, :, 0])), "grey_alpha": save(Image.fromarray(rgba[:, :, [0, 3]], "LA")),
            "rgb16": imagecodecs.png_encode(rgb.astype(np.uint16) * 257 + 3)}


@pytest.mark.parametrize("kind", list(_png_kinds()))
def test_png_texels_are_pillows_whichever_decoder_reads_them(kind, tmp_path):
    """libpng reads 8-bit RGB and RGBA PNGs, Pillow the rest: either way the texels and alpha are Pillow's own decoding."""
    import io
    import json

    from PIL import Image

    raw = _png_kinds()[kind]
    with Image.open(io.BytesIO(raw)) as im:
        pillow = np.array(im if im.mode in ("RGB", "RGBA") else im.convert("RGBA"), np.uint8)
    path = tmp_path / "a.gltf"
    positions, faces, uv = quad()
    b = Builder()
    mat = b.material(alphaMode="BLEND", pbrMetallicRoughness={"baseColorTexture": {"index": b.image(IMAGE[:, :, :3])}})
    b.node(name="q", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv))
    b.save(path, "external")
    (tmp_path / "tex.png").write_bytes(raw)
    doc = json.loads(path.read_text())
    doc["images"][0] = {"uri": "tex.png"}
    path.write_text(json.dumps(doc))
    got = read_gltf(path).materials[0]
    np.testing.assert_array_equal(got.base_color.data, pillow[:, :, :3])
    opacity = got.opacity.data[:, :, 0] if isinstance(got.opacity, Texture) else np.full(pillow.shape[:2], got.opacity)
    alpha = pillow[:, :, 3] / 255.0 if pillow.shape[2] == 4 else np.ones(pillow.shape[:2])
    np.testing.assert_array_equal(opacity, alpha.astype(np.float32))
    (tmp_path / "tex.png").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(AssetError, match=r"^images\[0\]: corrupt or truncated image \(image file is truncated"):
        read_gltf(path)
