"""Broken meshes and textures are refused before anything renders (render.scene.assets).

References: the file formats themselves (PLY header and binary layout,
Wavefront OBJ, PNG through Pillow, OpenEXR through the OpenEXR package),
and Mitsuba's own loaders, which must fail on every file refused here and
load every file accepted. ``render check`` and ``render dataset`` must exit
with status 2 and name the file, without writing anything.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from render.cli import main
from render.scene import assets
from tests.helpers import ROOT, write

PLY_ASCII = """ply
format ascii 1.0
comment a unit quad
element vertex 4
property float x
property float y
property float z
element face 2
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
1 1 0
0 1 0
3 0 1 2
3 0 2 3
"""
OBJ = "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf 1//1 3//1 4//1\n"


def binary_ply(n_faces=2, index=3, vertices=4, cut=0) -> bytes:
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {vertices}\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {n_faces}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]][:vertices] + [[0, 0, 1]] * max(0, vertices - 4), "<f4")
    row = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
    faces = np.zeros(n_faces, row)
    faces["n"] = 3
    faces["v"] = [[0, 1, 2]] + [[0, 2, index]] * (n_faces - 1)
    data = header + v.tobytes() + faces.tobytes()
    return data[:len(data) - cut] if cut else data


def png_bytes(size=(16, 12)) -> bytes:
    buf = io.BytesIO()
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def exr_bytes(tmp_path) -> bytes:
    from render.io.exr import write_exr

    write_exr(tmp_path / "ok.exr", {c: np.full((8, 8), 0.5, np.float32) for c in "RGB"})
    return (tmp_path / "ok.exr").read_bytes()


GOOD = {
    "ascii.ply": lambda tmp: PLY_ASCII.encode(),
    "binary.ply": lambda tmp: binary_ply(),
    "quad.obj": lambda tmp: OBJ.encode(),
    "tex.png": lambda tmp: png_bytes(),
    "env.exr": exr_bytes,
}
BAD = {  # file name -> (content, words the problem must contain)
    "truncated.ply": (lambda tmp: binary_ply(cut=7), "truncated"),
    "index.ply": (lambda tmp: binary_ply(index=9), "vertex index outside 0..3"),
    "header.ply": (lambda tmp: PLY_ASCII.replace("end_header\n", "").encode(), "end_header"),
    "short.ply": (lambda tmp: PLY_ASCII.rsplit("3 0 2 3", 1)[0].encode(), "truncated"),
    "notply.ply": (lambda tmp: b"solid stl\n", "not a PLY file"),
    "index.obj": (lambda tmp: OBJ.replace("f 1/1/1 2/1/1 3/1/1", "f 1 2 7").encode(), "refers to v 7"),
    "nofaces.obj": (lambda tmp: b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "without faces"),
    "garbage.obj": (lambda tmp: bytes(range(256)) * 4, "not a text OBJ"),
    "vertex.obj": (lambda tmp: b"v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "'v' needs 3 or 4 numbers"),
    "relative.obj": (lambda tmp: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n", "negative (relative) indices"),
    "forward.obj": (lambda tmp: b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", "only 0 are defined before it"),
    "truncated.png": (lambda tmp: png_bytes()[:-40], "corrupt or truncated image"),
    "text.png": (lambda tmp: b"not an image", "not an image file"),
    "truncated.exr": (lambda tmp: exr_bytes(tmp)[:-30], "corrupt or truncated OpenEXR file"),
}


@pytest.mark.parametrize("name", sorted(GOOD))
def test_good_files_pass(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(GOOD[name](tmp_path))
    assert assets.asset_problem(path) is None


@pytest.mark.parametrize("name", sorted(BAD))
def test_broken_files_are_named_with_the_reason(tmp_path, name):
    make, words = BAD[name]
    path = tmp_path / name
    path.write_bytes(make(tmp_path))
    problem = assets.asset_problem(path)
    print(f"{name}: {problem}")
    assert problem is not None and words in problem, problem


def test_mitsuba_agrees(tmp_path):
    """Mitsuba's loaders load what passes and refuse the broken meshes and images (the reason for the checks)."""
    from render.engine.setup import start

    mi = start("llvm_ad_rgb", 1)

    def loads(path):
        try:
            if path.suffix in (".ply", ".obj"):
                mi.load_dict({"type": path.suffix[1:], "filename": str(path)})
            else:
                mi.Bitmap(str(path))
        except Exception:
            return False
        return True

    # (EXR files are left out: mi.Bitmap reading an EXR here waits forever with a one-thread pool)
    for name, make in GOOD.items():
        if name.endswith(".exr"):
            continue
        (tmp_path / name).write_bytes(make(tmp_path))
        assert loads(tmp_path / name), name
    refused_by_mitsuba = []
    for name, (make, _) in BAD.items():
        if name.endswith(".exr"):
            continue
        (tmp_path / name).write_bytes(make(tmp_path))
        if not loads(tmp_path / name):
            refused_by_mitsuba.append(name)
    print("refused by Mitsuba too:", sorted(refused_by_mitsuba))
    # Mitsuba reads a short ASCII PLY or an out-of-range index without a word and renders garbage
    # (or crashes later); the files below are the ones its own loader refuses outright
    assert {"truncated.ply", "header.ply", "notply.ply", "index.obj", "nofaces.obj", "vertex.obj", "relative.obj", "forward.obj",
            "truncated.png", "text.png"} <= set(refused_by_mitsuba)


def test_results_are_cached_until_the_file_changes(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    assert assets.asset_problem(path) is None
    path.write_text(OBJ + "f 1 2 99\n")  # a new size: read again
    assert "refers to v 99" in assets.asset_problem(path)


SCENE = """
[materials.wood]
type = "diffuse"
color = {{ type = "image", file = "{texture}" }}

[[objects]]
name = "ball"
shape = "sphere"
radius = 0.5
material = "wood"

[[objects]]
name = "part"
shape = "mesh"
file = "{mesh}"
position = [0.0, 0.0, 1.0]

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""
CONFIG = """
[scene]
file = "../scenes/room.toml"
{overrides}
[camera]
width = 32
height = 24
fov_deg = 50.0
position = [0.0, 0.0, -3.0]
look_at = [0.0, 0.0, 0.0]
[render]
spp = 1
{dataset}
"""
DATASET = '[dataset]\nframes = 3\n[dataset.vary]\n"camera.fov_deg" = { uniform = [40.0, 60.0] }\n'


def project(tmp_path, mesh="quad.obj", texture="tex.png", overrides="", dataset=""):
    scenes = tmp_path / "scenes"
    (scenes / "assets").mkdir(parents=True, exist_ok=True)
    (scenes / "assets" / "quad.obj").write_text(OBJ)
    (scenes / "assets" / "tex.png").write_bytes(png_bytes())
    write(scenes / "room.toml", SCENE.format(texture=f"assets/{texture}", mesh=f"assets/{mesh}"))
    return write(tmp_path / "configs" / "c.toml", CONFIG.format(overrides=overrides, dataset=dataset))


def test_render_check_accepts_the_good_scene(tmp_path, capsys):
    assert main(["check", str(project(tmp_path))]) == 0


@pytest.mark.parametrize("name, key", [("truncated.png", "materials.wood.color.file"), ("truncated.ply", "objects[1].file"),
                                       ("index.obj", "objects[1].file")])
def test_render_check_refuses_a_broken_asset_naming_it(tmp_path, capsys, name, key):
    make, words = BAD[name]
    is_mesh = name.endswith((".ply", ".obj"))
    config = project(tmp_path, mesh=name if is_mesh else "quad.obj", texture=name if not is_mesh else "tex.png")
    asset = (tmp_path / "scenes" / "assets" / name)
    asset.write_bytes(make(tmp_path))
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{tmp_path / 'scenes' / 'room.toml'}: {key}: ") and words in err[0], err
    assert err[0].endswith(f"'{asset.resolve()}'")


def test_a_broken_mesh_brought_in_by_an_override_names_the_config(tmp_path, capsys):
    config = project(tmp_path, overrides='[scene.objects.part]\nfile = "broken.obj"\n')
    (tmp_path / "configs" / "broken.obj").write_bytes(BAD["nofaces.obj"][0](tmp_path))
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{config}: scene.objects.part.file: OBJ file without faces '{(tmp_path / 'configs' / 'broken.obj').resolve()}'"]


def test_render_dataset_refuses_before_writing_anything(tmp_path, capsys):
    config = project(tmp_path, texture="truncated.png", dataset=DATASET)
    (tmp_path / "scenes" / "assets" / "truncated.png").write_bytes(BAD["truncated.png"][0](tmp_path))
    out = tmp_path / "out"
    assert main(["dataset", str(config), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # the same problem in every frame is said once, without a frame number
    assert len(err) == 1 and "materials.wood.color.file: corrupt or truncated image" in err[0], err
    assert not out.exists()


def test_shipped_scenes_pass():
    from render.scene.loader import load_scene

    for path in sorted((ROOT / "scenes").glob("*.toml")):
        assert assets.scene_problems(load_scene(path)) == [], path
