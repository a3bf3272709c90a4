"""The shipped asset set (assets/): every file loads, is sized as the docs say, and has its licence row.

References: trimesh's and pygltflib's glTF readers (not the project's),
Pillow for the embedded images, OpenEXR for the HDRIs, and the glTF 2.0
specification for what a self-contained binary glTF holds. The licence
table (assets/LICENSES.md) must list exactly the files present; the set
must stay within the 20 MB the repository allows it.
"""

from __future__ import annotations

import io
import re

import numpy as np
import OpenEXR
import pygltflib
import pytest
import trimesh
from PIL import Image

from render.scene.asset_data import Texture
from render.scene.asset_import import read_asset
from render.scene.assets import asset_problem
from tests.helpers import ROOT

ASSETS = ROOT / "assets"
GLBS = sorted(ASSETS.glob("*.glb"))
HDRIS = sorted((ASSETS / "hdri").glob("*.exr"))
# float32 positions: 2^-24 relative on coordinates up to 1.5 m is 1e-7 m; 1e-6 m leaves room for the sums
POSITION_TOL_M = 1e-6


def licence_rows() -> dict[str, list[str]]:
    """File name -> the other cells of its row in assets/LICENSES.md."""
    rows = {}
    for line in (ASSETS / "LICENSES.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == 5 and cells[0] not in ("file", "---"):
            rows[cells[0]] = cells[1:]
    return rows


def images_of(gltf: pygltflib.GLTF2) -> list[Image.Image]:
    blob = gltf.binary_blob()
    out = []
    for image in gltf.images:
        view = gltf.bufferViews[image.bufferView]
        data = blob[view.byteOffset or 0: (view.byteOffset or 0) + view.byteLength]
        img = Image.open(io.BytesIO(data))
        img.load()  # decodes every pixel: a truncated or corrupt image raises here
        out.append(img)
    return out


def test_the_set_has_what_the_issue_asks():
    gltfs = [pygltflib.GLTF2().load(str(p)) for p in GLBS]
    textured = [p.name for p, g in zip(GLBS, gltfs) if any(m.pbrMetallicRoughness.baseColorTexture is not None for m in g.materials)]
    normal_mapped = [p.name for p, g in zip(GLBS, gltfs) if any(m.normalTexture is not None for m in g.materials)]
    assert len(GLBS) >= 10
    assert len(textured) >= 3, textured
    assert len(normal_mapped) >= 1
    assert len(HDRIS) >= 2


def test_the_licence_table_lists_exactly_the_files_present():
    present = {str(p.relative_to(ASSETS)) for p in ASSETS.rglob("*") if p.is_file()} - {"LICENSES.md"}
    rows = licence_rows()
    assert set(rows) == present
    for name, (source, author, licence, _changes) in rows.items():
        assert source and author and licence, name
        assert re.search(r"\b(pybullet|scikit-image|npm) ", source), f"{name}: the source names no registry package: {source}"
        assert re.search(r"\d+\.\d+\.\d+", source), f"{name}: the source names no version: {source}"


def test_the_whole_set_is_within_20_mb():
    total = sum(p.stat().st_size for p in ASSETS.rglob("*") if p.is_file())
    assert total <= 20 * 2**20, total


@pytest.mark.parametrize("path", GLBS, ids=lambda p: p.name)
def test_each_glb_is_self_contained_and_its_textures_decode(path):
    gltf = pygltflib.GLTF2().load(str(path))
    assert gltf.asset.version == "2.0"
    assert [b.uri for b in gltf.buffers] == [None]  # one buffer, the GLB's own binary chunk
    assert all(i.uri is None and i.bufferView is not None for i in gltf.images)
    assert not gltf.extensionsRequired
    for img in images_of(gltf):
        assert img.mode in ("RGB", "RGBA", "L"), img.mode
        assert min(img.size) >= 16
    assert gltf.asset.copyright, "the author and licence ride in the file too"


@pytest.mark.parametrize("path", GLBS, ids=lambda p: p.name)
def test_each_glb_stands_at_the_origin_in_metres(path):
    scene = trimesh.load(path)  # trimesh's own glTF reader, node transforms applied
    mesh = scene.to_geometry()
    assert len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all()
    lo, hi = mesh.bounds
    extent = hi - lo
    # real objects on a table, in metres: a 6 mm domino's thickness up to a 1.5 m table
    assert extent.min() >= 0.005 and extent.max() <= 2.0, extent
    assert abs(lo[1]) <= POSITION_TOL_M  # its base at y = 0: it stands on whatever it is placed on
    assert np.abs((lo + hi)[[0, 2]] / 2).max() <= POSITION_TOL_M  # centred in x and z
    # counter-clockwise triangles seen from outside: a closed mesh (welded at uv and normal seams) has positive volume
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if mesh.is_watertight:
        assert mesh.volume > 0


@pytest.mark.parametrize("path", GLBS, ids=lambda p: p.name)
def test_each_glb_reads_through_the_projects_reader_as_trimesh_reads_it(path):
    asset = read_asset(path)
    reference = trimesh.load(path).to_geometry()
    # the same triangles (trimesh keeps every primitive's vertices) and the same bounds, to float32 rounding
    assert sum(len(p.faces) for p in asset.parts) == len(reference.faces)
    assert np.abs(asset.bounds() - reference.bounds).max() <= POSITION_TOL_M
    gltf = pygltflib.GLTF2().load(str(path))
    for m in asset.materials:
        if isinstance(m.base_color, Texture):
            assert m.base_color.encoding == "srgb"  # glTF: a base colour texture is sRGB
        if m.normal_map is not None:
            assert m.normal_map.encoding == "linear" and m.normal_map.channels == 3
    assert sum(isinstance(m.base_color, Texture) for m in asset.materials) == sum(
        m.pbrMetallicRoughness.baseColorTexture is not None for m in gltf.materials)
    assert sum(m.normal_map is not None for m in asset.materials) == sum(m.normalTexture is not None for m in gltf.materials)


def normal_maps():
    for path in GLBS:
        gltf = pygltflib.GLTF2().load(str(path))
        images = images_of(gltf)
        for m in gltf.materials:
            if m.normalTexture is not None:
                yield path.name, np.asarray(images[gltf.textures[m.normalTexture.index].source].convert("RGB"), dtype=np.float64)


@pytest.mark.parametrize("name,texels", list(normal_maps()), ids=lambda v: v if isinstance(v, str) else "")
def test_normal_maps_hold_unit_normals_out_of_the_surface(name, texels):
    n = texels / 255.0 * 2.0 - 1.0
    # 8-bit components are within 1/255 of the true ones: |n| within sqrt(3)/255 < 0.007 of 1
    assert np.abs(np.linalg.norm(n, axis=-1) - 1.0).max() < 0.007
    assert (n[..., 2] > 0).all()  # tangent space: blue out of the surface


def test_the_gravel_slabs_normal_map_raises_what_its_photograph_shows_bright():
    """The derived normal map follows glTF's convention against the slab's own colour texture.

    tools/make_assets.py takes the gravel photograph's grey as height (bright
    stones high) and stores the base colour as that grey times a tint whose
    red is 1: the red channel is the height, to 8-bit rounding. A surface
    z = h(u, row) has its normal along (-dh/du, +dh/drow, 1) in glTF's tangent
    space (red +x along +u, green +y towards the top of the image, where rows
    grow downwards). Computed here with numpy's central differences (not the
    Sobel filter the build uses), the two agree in direction: correlation
    0.95 for both components (measured); a flipped axis gives -0.95, a swapped
    pair about 0. The bound 0.8 leaves room for Sobel's smoothing across the
    gradient.
    """
    gltf = pygltflib.GLTF2().load(str(ASSETS / "gravel_slab.glb"))
    images = images_of(gltf)
    (material,) = gltf.materials
    base = np.asarray(images[gltf.textures[material.pbrMetallicRoughness.baseColorTexture.index].source].convert("RGB"), dtype=np.float64)
    n = np.asarray(images[gltf.textures[material.normalTexture.index].source].convert("RGB"), dtype=np.float64) / 255.0 * 2.0 - 1.0
    dh_drow, dh_du = np.gradient(base[..., 0] / 255.0)
    assert np.corrcoef(n[..., 0].ravel(), -dh_du.ravel())[0, 1] > 0.8
    assert np.corrcoef(n[..., 1].ravel(), dh_drow.ravel())[0, 1] > 0.8


@pytest.mark.parametrize("path", HDRIS, ids=lambda p: p.name)
def test_each_hdri_is_an_equirectangular_radiance_map(path):
    assert asset_problem(path) is None  # the check `render check` runs on an envmap file
    with OpenEXR.File(str(path)) as f:
        rgb = np.asarray(f.channels()["RGB"].pixels, dtype=np.float64)  # R, G and B read as one (H, W, 3) array
    h, w, _ = rgb.shape
    assert w == 2 * h  # equirectangular: 360 x 180 degrees
    assert np.isfinite(rgb).all() and (rgb >= 0).all() and rgb.max() > 0
