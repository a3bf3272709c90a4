"""An OBJ asset rendered: the texture's orientation and sRGB decoding survive OBJ's conventions.

An emissive OBJ quad (``map_Ke``; OBJ's texture v grows upwards) seen
head-on must show the image upright: the radiance at each pixel centre is
the sRGB-decoded texel (colour-science) of the point the pixel sees, found from the frame's
own K, R, t by the test's ray-plane intersection. The texture is made of
8x8 blocks of one colour, and only pixels seeing a block's interior are
compared, so the bilinear filter returns the block's colour exactly.
Tolerance: the issue's 1 % (measured: 2e-6, Mitsuba's float32 sRGB decoding; with the
texture upside down every pixel is off).
"""

from __future__ import annotations

import json

import colour
import numpy as np
from PIL import Image

from render.cli import main
from tests.helpers import read_exr, write

BLOCKS, BLOCK_PX = 4, 8
W = H = 48
#: the quad's corners (x, y, z, u, v): x, y in [-1, 1], z = 0, facing +z (the camera); OBJ texture coordinates (v up)
CORNERS = [(-1, -1, 0, 0, 0), (1, -1, 0, 1, 0), (1, 1, 0, 1, 1), (-1, 1, 0, 0, 1)]


def _texture(tmp_path) -> np.ndarray:
    rng = np.random.default_rng(7)
    blocks = rng.integers(20, 236, (BLOCKS, BLOCKS, 3), dtype=np.uint8)
    Image.fromarray(np.repeat(np.repeat(blocks, BLOCK_PX, axis=0), BLOCK_PX, axis=1)).save(tmp_path / "tex.png")
    return blocks


def _obj(tmp_path) -> str:
    (tmp_path / "quad.mtl").write_text("newmtl glow\nKd 0 0 0\nKs 0 0 0\nmap_Ke tex.png\n")
    v = "".join(f"v {x} {y} {z}\n" for x, y, z, _, _ in CORNERS)
    vt = "".join(f"vt {u} {w}\n" for _, _, _, u, w in CORNERS)
    (tmp_path / "quad.obj").write_text("mtllib quad.mtl\n" + v + vt + "usemtl glow\nf 1/1 2/2 3/3 4/4\n")
    return "quad.obj"


def _render(tmp_path, asset: str, units: str = "m"):
    write(tmp_path / "scene.toml", f'[[objects]]\nname = "quad"\nshape = "asset"\nfile = "{asset}"\nunits = "{units}"\n')
    config = write(tmp_path / "c.toml", f'[scene]\nfile = "scene.toml"\n[camera]\nwidth = {W}\nheight = {H}\nfx = 40.0\nfy = 40.0\n'
                                        f'cx = 23.5\ncy = 23.5\nposition = [0.1, -0.05, 3.0]\nlook_at = [0.1, -0.05, 0.0]\n'
                                        '[render]\nspp = 4\nmax_depth = 2\n')
    assert main(["image", str(config), "--out", str(tmp_path / "out")]) == 0
    return read_exr(tmp_path / "out" / "c.exr"), json.loads((tmp_path / "out" / "c.json").read_text())["camera"]


def _expected(blocks: np.ndarray, cam: dict):
    """Each pixel centre's point on the quad (z = 0) -> the block it sees (glTF/image rows: row 0 at the top, +y)."""
    K, R, t = (np.asarray(cam[k], float) for k in ("K", "R", "t"))
    rows, cols = np.mgrid[0:H, 0:W]
    rays = np.stack([cols.ravel(), rows.ravel(), np.ones(H * W)], axis=1) @ np.linalg.inv(K).T @ R  # world directions
    centre = -R.T @ t
    s = -centre[2] / rays[:, 2]
    x, y = (centre[0] + s * rays[:, 0]).reshape(H, W), (centre[1] + s * rays[:, 1]).reshape(H, W)
    u, v_down = (x + 1) / 2, (1 - y) / 2  # the image's column and row fractions: its top row is at y = +1
    # a pixel's samples spread over half its footprint (3 m / 40 px) each side, the bilinear filter over half a texel
    # (0.5 m / 8): one footprint, 0.075 m, from a block's edge keeps both inside the block
    margin_m = 3.0 / 40.0
    fu, fv = u * BLOCKS, v_down * BLOCKS
    block_m = 2.0 / BLOCKS
    interior = ((np.minimum(fu % 1, 1 - fu % 1) * block_m > margin_m) & (np.minimum(fv % 1, 1 - fv % 1) * block_m > margin_m)
                & (u > 0) & (u < 1) & (v_down > 0) & (v_down < 1))
    texel = blocks[np.clip(fv.astype(int), 0, BLOCKS - 1), np.clip(fu.astype(int), 0, BLOCKS - 1)]
    return colour.cctf_decoding(texel / 255.0, function="sRGB"), interior


def test_obj_texture_upright_and_decoded(tmp_path):
    blocks = _texture(tmp_path)
    exr, cam = _render(tmp_path, _obj(tmp_path))
    expected, interior = _expected(blocks, cam)
    assert interior.sum() > 200  # a good part of the 16 blocks' interiors
    radiance = np.stack([exr[c] for c in "RGB"], axis=2)
    np.testing.assert_allclose(radiance[interior], expected[interior], rtol=0.01)
