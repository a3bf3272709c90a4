"""Broken glTF files are refused by ``render check`` and ``render image`` with one line each, exit 2, nothing written.

Every case starts from a good file written by pygltflib and breaks one
thing in it (bytes cut off, a JSON value changed, a file removed); the line
must be ``<scene>: objects[0].file: '<file>': <what is wrong>`` (or
``objects[0].units`` for units a glTF does not take) and say what is wrong
in the words the test expects.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from render.cli import main
from tests.helpers import write
from tests.scene.gltf_builder import Builder, box, quad

CONFIG = """
[scene]
file = "scene.toml"
[camera]
width = 64
height = 48
fx = 60.0
position = [0.0, 0.0, 3.0]
look_at = [0.0, 0.0, 0.0]
"""


def good(folder: Path, buffer: str = "external", texture: bool = False) -> Path:
    b = Builder()
    positions, faces = box()
    mat = None
    if texture:
        mat = b.material(pbrMetallicRoughness={"baseColorTexture": {"index": b.image(np.full((2, 2, 3), 200, np.uint8))}})
        positions, faces, uv = quad()
        b.node(name="n", mesh=b.mesh(positions, faces, material=mat, TEXCOORD_0=uv))
    else:
        b.node(name="n", mesh=b.mesh(positions, faces))
    return b.save(folder / ("a.glb" if buffer == "glb" else "a.gltf"), buffer)


def edit(path: Path, change) -> Path:
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
    return path


def cut(path: Path, fraction: float) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    return path


def with_nan(folder: Path) -> Path:
    b = Builder()
    positions, faces = box()
    positions[3] = [np.nan, 0.0, 0.0]
    b.node(name="n", mesh=b.mesh(positions, faces))
    return b.save(folder / "a.gltf", "datauri")


def flat(folder: Path) -> Path:
    b = Builder()
    _, faces = box()
    b.node(name="n", mesh=b.mesh(np.full((8, 3), 0.25, np.float32), faces))
    return b.save(folder / "a.glb")


def cycle(doc):
    doc["nodes"].append({"name": "m", "children": [0]})
    doc["nodes"][0]["children"] = [1]


def garbage_image(folder: Path) -> Path:
    path = edit(good(folder, texture=True), lambda d: d["images"][0].update(uri="tex.png", bufferView=None))
    (folder / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    return edit(path, lambda d: d["images"][0].pop("bufferView"))


CASES = {
    "truncated_glb": (lambda f: cut(good(f, "glb"), 0.7), "file", "truncated GLB"),
    "missing_bin": (lambda f: (good(f), (f / "a.bin").unlink())[0], "file", "buffers[0].uri: missing file"),
    "short_buffer": (lambda f: edit(good(f), lambda d: d["accessors"][0].update(count=4000)), "file", "need"),
    "index_out_of_range": (lambda f: edit(good(f), lambda d: d["accessors"][0].update(count=3)), "file", "out of range (POSITION has 3"),
    "cycle": (lambda f: edit(good(f), cycle), "file", "cycle"),
    "wrong_type": (lambda f: edit(good(f), lambda d: d["nodes"][0].update(mesh="zero")), "file", "nodes[0].mesh: must be an integer (the glTF schema)"),
    "nan_position": (with_nan, "file", "vertex 3 is not finite"),
    "missing_texture": (lambda f: edit(good(f, texture=True), lambda d: d["images"][0].update(uri="gone.png", bufferView=None) or
                                       d["images"][0].pop("bufferView")), "file", "missing image file"),
    "undecodable_texture": (garbage_image, "file", "images[0]"),
    "no_triangles": (lambda f: edit(good(f), lambda d: d["meshes"][0]["primitives"][0].update(mode=1)), "file", "no triangles"),
    "draco": (lambda f: edit(good(f), lambda d: d.update(extensionsRequired=["KHR_draco_mesh_compression"])), "file",
              "KHR_draco_mesh_compression: not supported"),
    "zero_extent": (flat, "file", "zero extent"),
    "not_json": (lambda f: (f / "a.gltf").write_text("{ nope") and f / "a.gltf", "file", "JSON syntax error"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_check_refuses_a_broken_gltf(name, tmp_path, capsys):
    make, key, words = CASES[name]
    path = make(tmp_path)
    write(tmp_path / "scene.toml", f'[[objects]]\nshape = "asset"\nfile = "{path.name}"\n')
    config = write(tmp_path / "c.toml", CONFIG)
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"{tmp_path / 'scene.toml'}: objects[0].{key}: '{path}': "), err[0]
    assert words in err[0], err[0]
    assert "Traceback" not in err[0]


@pytest.mark.parametrize("name", ["truncated_glb", "draco"])
def test_image_refuses_and_writes_nothing(name, tmp_path, capsys):
    path = CASES[name][0](tmp_path)
    write(tmp_path / "scene.toml", f'[[objects]]\nshape = "asset"\nfile = "{path.name}"\n')
    config = write(tmp_path / "c.toml", CONFIG)
    out = tmp_path / "out"
    assert main(["image", str(config), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "objects[0].file" in err[0], err
    assert not out.exists()


def test_units_other_than_metres_are_refused_for_gltf(tmp_path, capsys):
    path = good(tmp_path)
    write(tmp_path / "scene.toml", f'[[objects]]\nshape = "asset"\nfile = "{path.name}"\nunits = "cm"\n')
    config = write(tmp_path / "c.toml", CONFIG)
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{tmp_path / 'scene.toml'}: objects[0].units: '{path}': "), err
    assert "metres" in err[0]


def test_units_that_are_no_unit_are_refused(tmp_path, capsys):
    path = good(tmp_path)
    write(tmp_path / "scene.toml", f'[[objects]]\nshape = "asset"\nfile = "{path.name}"\nunits = "ft"\n')
    config = write(tmp_path / "c.toml", CONFIG)
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f"{tmp_path / 'scene.toml'}: objects[0].units: " in err[0], err


def test_an_override_bringing_a_broken_asset_names_the_config(tmp_path, capsys):
    good(tmp_path)
    broken = cut(good(tmp_path, "glb"), 0.5)
    write(tmp_path / "scene.toml", '[[objects]]\nname = "thing"\nshape = "asset"\nfile = "a.gltf"\n')
    config = write(tmp_path / "c.toml", CONFIG + f'[scene.objects.thing]\nfile = "{broken.name}"\n')
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{config}: scene.objects.thing.file: '{broken}': truncated GLB"), err


def test_a_good_file_passes_check(tmp_path, capsys):
    path = good(tmp_path, "glb")
    write(tmp_path / "scene.toml", f'[[objects]]\nshape = "asset"\nfile = "{path.name}"\n')
    assert main(["check", str(write(tmp_path / "c.toml", CONFIG))]) == 0
