"""`render check` on broken OBJ, MTL and PLY assets: exit status 2, one line naming the scene, the key and the asset.

The bad files are the issue's list (a .mtl naming a missing map, a missing
.mtl, a PLY whose face list is cut off, an OBJ index out of range, NaN
vertices, zero extent, an undecodable texture), made here; a good OBJ and
PLY pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.cli import main
from tests.helpers import write

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
GOOD_OBJ = "mtllib m.mtl\n" + TRI + "usemtl a\nf 1/1 2/2 3/3\n"


def _ply(cut: int = 0) -> bytes:
    header = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              b"element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    data = header + np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes() + b"\x03" + np.array([0, 1, 2], "<i4").tobytes()
    return data[:len(data) - cut]


#: asset file -> (files to write, words the message holds)
BAD = {
    "missing_map.obj": ({"missing_map.obj": GOOD_OBJ, "m.mtl": "newmtl a\nmap_Kd wood.png\n"}, "m.mtl map_Kd 'wood.png': no such file"),
    "missing_mtl.obj": ({"missing_mtl.obj": GOOD_OBJ}, "mtllib 'm.mtl': no such file"),
    "index.obj": ({"index.obj": TRI + "f 1 2 9\n"}, "refers to v 9, but only 3 are defined"),
    "nan.obj": ({"nan.obj": TRI.replace("v 1 0 0", "v nan 0 0") + "f 1 2 3\n"}, "not finite"),
    "flat.obj": ({"flat.obj": "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n"}, "zero extent"),
    "texture.obj": ({"texture.obj": GOOD_OBJ, "m.mtl": "newmtl a\nmap_Kd t.png\n", "t.png": b"\x89PNG\r\n\x1a\ngarbage"}, "map_Kd 't.png': "),
    "cut.ply": ({"cut.ply": _ply(cut=6)}, "truncated: face 0 of 1 is cut off"),
}


def _project(tmp_path, asset: str, files: dict, units: str = "m"):
    for name, data in files.items():
        (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    scene = write(tmp_path / "scene.toml", f'[[objects]]\nname = "thing"\nshape = "asset"\nfile = "{asset}"\nunits = "{units}"\n\n'
                                           '[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
    config = write(tmp_path / "c.toml", '[scene]\nfile = "scene.toml"\n[camera]\nwidth = 32\nheight = 24\nfov_deg = 50.0\n'
                                        'position = [0.0, 0.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\n[render]\nspp = 1\n')
    return scene, config


def test_good_assets_pass(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.zeros((2, 2, 3), np.uint8)).save(tmp_path / "wood.png")
    _, config = _project(tmp_path, "good.obj", {"good.obj": GOOD_OBJ, "m.mtl": "newmtl a\nmap_Kd wood.png\n"})
    assert main(["check", str(config)]) == 0, capsys.readouterr().err
    _, config = _project(tmp_path, "good.ply", {"good.ply": _ply()}, units="mm")
    assert main(["check", str(config)]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("asset", sorted(BAD))
def test_broken_asset_one_line_exit_2(tmp_path, capsys, asset):
    files, words = BAD[asset]
    scene, config = _project(tmp_path, asset, files)
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"{scene}: objects[0].file: '{(tmp_path / asset).resolve()}': ") and words in err[0], err
