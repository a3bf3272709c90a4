"""Scene files (render.scene.loader): relative files, per-config overrides, and the keys errors name.

References: the path rules of DESIGN.md, checked with ``pathlib`` (a scene
path is relative to the config's folder, a mesh or texture in the scene to
the scene's folder, a file in an override to the config's folder; the working
folder never matters), and the error format ``file: dotted.key: message``,
where an override's problem names the config and ``scene.objects.<name>.<field>``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from render.api import load_config
from render.errors import ConfigError, SceneError
from render.scene.loader import apply_overrides, load_scene
from tests.conftest import TRIANGLE_OBJ
from tests.helpers import write

POSE = "position = [0.0, 0.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\n"
CAMERA = f"width = 64\nheight = 48\nfx = 60.0\n{POSE}"


# ---------------------------------------------------------------- through the config (moved from tests/test_config.py)


def test_relative_paths_resolve_against_the_config_folder(project, tmp_path, monkeypatch):
    """Scene path from the config's folder, mesh from the scene's, override files from the config's."""
    project(CAMERA, scene='\n[scene.objects.tri]\nfile = "meshes/other.obj"\n')
    (tmp_path / "configs" / "meshes").mkdir()
    (tmp_path / "configs" / "meshes" / "other.obj").write_text(TRIANGLE_OBJ)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the working folder must not matter
    loaded = load_config(Path("..") / "configs" / "c.toml")
    assert Path(loaded.cfg.scene.file) == (tmp_path / "scenes" / "ball.toml").resolve()
    assert Path(loaded.scene.path) == (tmp_path / "scenes" / "ball.toml").resolve()
    assert Path(loaded.scene.object("tri").file) == (tmp_path / "configs" / "meshes" / "other.obj").resolve()


def test_scene_file_mesh_is_relative_to_the_scene(project, tmp_path):
    loaded = load_config(project(CAMERA))
    assert Path(loaded.scene.object("tri").file) == (tmp_path / "scenes" / "meshes" / "triangle.obj").resolve()


def test_absolute_scene_path_is_kept(project, tmp_path):
    cfg = project(CAMERA)
    absolute = (tmp_path / "scenes" / "ball.toml").resolve()
    cfg.write_text(cfg.read_text().replace("../scenes/ball.toml", str(absolute)))
    assert Path(load_config(cfg).cfg.scene.file) == absolute


def test_overrides_change_the_named_object(project):
    cfg = project(CAMERA, scene="\n[scene.objects.ball]\nradius = 0.25\nposition = [0.0, 1.0, 0.0]\n")
    loaded = load_config(cfg)
    ball = loaded.scene.object("ball")
    assert ball.radius == 0.25 and ball.position == [0.0, 1.0, 0.0]
    assert loaded.scene.object("tri").file.endswith("triangle.obj")  # the other object is untouched


# ---------------------------------------------------------------- load_scene itself
SCENE = """
[materials.wood]
type = "diffuse"
color = { type = "image", file = "tex/wood.png" }

[[objects]]
name = "ball"
shape = "sphere"
radius = 0.5
material = "wood"

[[objects]]
name = "tri"
shape = "mesh"
file = "meshes/triangle.obj"

[[lights]]
type = "envmap"
file = "env/sky.exr"
"""


@pytest.fixture
def scene_dir(tmp_path):
    """A scene file with a mesh, an image texture and an environment map in sub-folders."""
    folder = tmp_path / "scenes"
    write(folder / "meshes" / "triangle.obj", TRIANGLE_OBJ)
    write(folder / "tex" / "wood.png", "not read here")
    write(folder / "env" / "sky.exr", "not read here")
    write(folder / "room.toml", SCENE)
    return folder


def test_files_in_a_scene_resolve_against_its_folder(scene_dir, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    scene = load_scene(Path("scenes") / "room.toml")
    assert scene.object("tri").file == str((scene_dir / "meshes" / "triangle.obj").resolve())
    assert scene.materials["wood"].color.file == str((scene_dir / "tex" / "wood.png").resolve())
    assert scene.lights[0].file == str((scene_dir / "env" / "sky.exr").resolve())
    assert scene.path == str(Path("scenes") / "room.toml")


@pytest.mark.parametrize("missing, key", [("meshes/triangle.obj", "objects[1].file"), ("tex/wood.png", "materials.wood.color.file"),
                                          ("env/sky.exr", "lights[0].file")])
def test_a_missing_file_is_a_scene_error_naming_its_key(scene_dir, missing, key):
    (scene_dir / missing).unlink()
    with pytest.raises(SceneError) as e:
        load_scene(scene_dir / "room.toml")
    assert e.value.lines == [f"{scene_dir / 'room.toml'}: {key}: no such file '{(scene_dir / missing).resolve()}'"]


def test_a_mesh_must_be_obj_or_ply(scene_dir):
    write(scene_dir / "meshes" / "part.stl", "solid")
    (scene_dir / "room.toml").write_text(SCENE.replace("triangle.obj", "part.stl"))
    with pytest.raises(SceneError) as e:
        load_scene(scene_dir / "room.toml")
    assert e.value.lines == [f"{scene_dir / 'room.toml'}: objects[1].file: must be one of .obj, .ply (got 'part.stl')"]


def test_an_override_error_names_the_config_and_the_object(scene_dir, tmp_path):
    config = tmp_path / "configs" / "c.toml"
    with pytest.raises(ConfigError) as e:
        load_scene(scene_dir / "room.toml", {"ball": {"radius": -1.0}}, overrides_file=config)
    assert e.value.lines == [f"{config}: scene.objects.ball.radius: must be > 0.0 (got -1.0)"]
    with pytest.raises(ConfigError) as e:
        load_scene(scene_dir / "room.toml", {"lamp": {"radius": 1.0}}, overrides_file=config)
    assert e.value.lines == [f"{config}: scene.objects.lamp: no object of that name in {scene_dir / 'room.toml'}"]
    # a file named in an override is looked for next to the config, and reported as the config's
    with pytest.raises(ConfigError) as e:
        load_scene(scene_dir / "room.toml", {"tri": {"file": "meshes/triangle.obj"}}, overrides_file=config)
    assert e.value.lines == [f"{config}: scene.objects.tri.file: no such file '{(config.parent / 'meshes' / 'triangle.obj').resolve()}'"]


def test_problems_of_the_file_itself_name_the_scene(scene_dir):
    (scene_dir / "room.toml").write_text(SCENE.replace("radius = 0.5", "radius = 0.5\nwobble = 2"))
    with pytest.raises(SceneError) as e:
        load_scene(scene_dir / "room.toml")
    assert e.value.lines == [f"{scene_dir / 'room.toml'}: objects[0].wobble: unknown key"]
    (scene_dir / "room.toml").write_text("[[objects]\n")
    with pytest.raises(SceneError) as e:
        load_scene(scene_dir / "room.toml")
    assert e.value.lines[0].startswith(f"{scene_dir / 'room.toml'}: invalid TOML")


def test_apply_overrides_copies_and_reports():
    raw = {"objects": [{"name": "ball", "shape": "sphere", "radius": 0.5}, {"shape": "disk", "radius": 0.1}]}
    out, touched, missing = apply_overrides(raw, {"ball": {"radius": 0.2}, "object_2": {"radius": 0.3}, "nope": {}})
    assert [o["radius"] for o in out["objects"]] == [0.2, 0.3]  # an unnamed object answers to object_<n>
    assert touched == {0: "ball", 1: "object_2"} and missing == ["nope"]
    assert raw["objects"][0]["radius"] == 0.5  # the parsed scene is not changed


def test_a_rectangles_size_takes_its_scale(tmp_path):
    scene = write(tmp_path / "s.toml", """
        [[objects]]
        name = "card"
        shape = "rectangle"
        size = [2.0, 1.0]
        scale = [3.0, 0.5, 1.0]
        """)
    card = load_scene(scene).object("card")
    assert card.rectangle_size_m() == (6.0, 0.5)  # local x and y lengths, each times its own scale
