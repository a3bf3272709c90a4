"""PLY assets (render.scene.ply_asset).

References: trimesh's PLY reader (an independent parser) for positions,
faces, normals, colours and texture coordinates; colour-science's sRGB
decoding (IEC 61966-2-1) for the 8-bit vertex colours; the PLY format
(Greg Turk's) for the hand-written files.
"""

from __future__ import annotations

import colour
import numpy as np
import pytest
import trimesh
from PIL import Image

from render.scene import asset_files
from render.scene.asset_data import AssetError
from render.scene.ply_asset import read_ply


def _mesh() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=30.0)  # mm, as a BOP model
    mesh.vertices += [5.0, -2.0, 7.0]
    mesh.visual.vertex_colors = np.random.default_rng(3).integers(0, 256, (len(mesh.vertices), 4), dtype=np.uint8)
    return mesh


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_matches_trimesh(tmp_path, encoding):
    path = tmp_path / "obj_000012.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(_mesh(), encoding=encoding, vertex_normal=True))
    asset = read_ply(path, "mm")
    ref = trimesh.load(path, process=False)
    part = asset.parts[0]
    assert asset.bop_obj_id == 12 and asset.units == "mm" and len(asset.parts) == 1
    # the file holds float32 (binary) or its decimal print (ascii); both readers get the same numbers, x 1e-3 exactly rounded
    np.testing.assert_allclose(part.positions, ref.vertices * 1e-3, rtol=1e-15)
    np.testing.assert_array_equal(part.faces, ref.faces)
    # trimesh keeps the file's normals (float32): ours are those, renormalised in float64 (float32 rounding, 1e-7)
    np.testing.assert_allclose(part.normals, ref.vertex_normals, atol=2e-7)
    expected = colour.cctf_decoding(ref.visual.vertex_colors[:, :3] / 255.0, function="sRGB")
    np.testing.assert_allclose(part.colors, expected, rtol=1e-12, atol=1e-15)
    assert asset.materials[0].base_color == (1.0, 1.0, 1.0)  # the vertex colours are the albedo
    np.testing.assert_allclose(asset.bounds(), ref.bounds * 1e-3, rtol=1e-15)


def _textured_ply(tmp_path, faces_text, n_faces, extra_header="") -> None:
    """A BOP-style textured model: texture_u/texture_v per vertex, the image named in a comment; mixed polygons."""
    (tmp_path / "m.ply").write_text(
        "ply\nformat ascii 1.0\ncomment TextureFile tex.png\n" + extra_header +
        "element vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        "property float texture_u\nproperty float texture_v\n"
        f"element face {n_faces}\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 0 0\n10 0 0 1 0\n10 10 0 1 1\n0 10 0 0 1\n5 15 0 0.5 0.25\n" + faces_text)


def test_texture_and_polygons(tmp_path):
    _textured_ply(tmp_path, "4 0 1 2 3\n3 3 2 4\n", 2)
    texels = np.random.default_rng(4).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    Image.fromarray(texels).save(tmp_path / "tex.png")
    asset = read_ply(tmp_path / "m.ply", "cm")
    ref = trimesh.load(tmp_path / "m.ply", process=False)
    part = asset.parts[0]
    assert asset.bop_obj_id is None
    assert len(part.faces) == len(ref.faces) == 3  # the quad fanned into two triangles
    np.testing.assert_allclose(np.sort(trimesh.triangles.area(part.positions[part.faces])),
                               np.sort(ref.area_faces) * 1e-4, rtol=1e-12)
    # trimesh keeps the file's v (up, OpenGL); the Asset glTF's (down)
    np.testing.assert_allclose(part.uv0, np.column_stack([ref.visual.uv[:, 0], 1.0 - ref.visual.uv[:, 1]]), atol=1e-7)
    np.testing.assert_allclose(part.uv0[4], [0.5, 0.75])
    tex = asset.materials[0].base_color
    assert tex.encoding == "srgb"
    np.testing.assert_array_equal(tex.data, texels)


def _binary(cut=0, index=2, vertices=((0, 0, 0), (1, 0, 0), (0, 1, 0))):
    v = np.asarray(vertices, "<f4")
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\n"
              "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n").encode()
    row = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
    faces = np.zeros(2, row)
    faces["n"] = 3
    faces["v"] = [[0, 1, 2], [0, 1, index]]
    data = header + v.tobytes() + faces.tobytes()
    return data[:len(data) - cut]


def _error(tmp_path, data, units="m", name="x.ply") -> AssetError:
    (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    with pytest.raises(AssetError) as e:
        read_ply(tmp_path / name, units)
    assert "\n" not in str(e.value)
    return e.value


def test_bad_files(tmp_path):
    assert "truncated" in _error(tmp_path, _binary(cut=5)).args[0]  # the face list cut off
    assert "vertex index outside 0..2" in _error(tmp_path, _binary(index=3)).args[0]
    assert "not finite" in _error(tmp_path, _binary(vertices=((0, 0, 0), (np.nan, 0, 0), (0, 1, 0)))).args[0]
    assert "zero extent" in _error(tmp_path, _binary(vertices=((1, 2, 3),) * 3)).args[0]
    assert _error(tmp_path, _binary(), units="ft").args[0].startswith("units: ")
    point_cloud = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n"
    assert "without faces" in _error(tmp_path, point_cloud).args[0]
    _textured_ply(tmp_path, "3 0 1 2\n", 1)
    with pytest.raises(AssetError, match="TextureFile 'tex.png': no such file"):
        read_ply(tmp_path / "m.ply")
    (tmp_path / "tex.png").write_bytes(b"not a png")
    with pytest.raises(AssetError, match="TextureFile 'tex.png': not an image file"):
        read_ply(tmp_path / "m.ply")
    _textured_ply(tmp_path, "3 0 1 2\n", 2)  # the ascii face list cut off
    with pytest.raises(AssetError, match="truncated"):
        read_ply(tmp_path / "m.ply")


def test_srgb_decoding():
    """The vertex colours' sRGB decoding against colour-science's (IEC 61966-2-1), to float64 rounding."""
    x = np.linspace(0.0, 1.0, 257)
    np.testing.assert_allclose(asset_files.srgb_to_linear(x), colour.cctf_decoding(x, function="sRGB"), rtol=1e-12, atol=1e-15)
