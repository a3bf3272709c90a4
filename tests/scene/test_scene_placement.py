"""A ``[placement]`` in a scene file: the same frames as the same table in the config, its assets found from the scene's folder.

Two datasets of one table top with three test meshes scattered on it
(``tests/placement/shapes.py``, PLY), rendered at 64 x 48 by ``render
dataset`` (:func:`render.cli.main`, in this process): one whose scene file
holds the ``[placement]`` (the config in another folder), one whose config
holds the same table and whose scene file has none. The reference of each
is the other (two independent paths: the scene loader's table resolved
against the scene's folder, the config's against the config's); ``render
image`` of the first is checked against its dataset's frame 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import trimesh

from render.cli import main
from tests.helpers import write
from tests.placement.shapes import write_shapes

W, H = 64, 48
FRAMES = 2
SHAPES = ("box", "sphere", "cylinder")

SCENE = """
[[objects]]
name = "table"
shape = "box"
size = [0.5, 0.05, 0.4]
position = [0.0, 0.725, 0.0]
material = { type = "diffuse", color = [0.6, 0.55, 0.5] }

[[lights]]
name = "key"
type = "point"
position = [0.3, 1.6, 0.4]
intensity = [3.0, 3.0, 3.0]

[[lights]]
type = "constant"
radiance = [0.2, 0.2, 0.2]
"""


def placement(assets: list[str]) -> str:
    """A scatter of 2 or 3 of ``assets`` on the table (its top at y = 0.75 m)."""
    return f"""
[placement]
method = "scatter"
support = "table"
region = {{ min = [-0.18, 0.7, -0.13], max = [0.18, 0.8, 0.13] }}
[[placement.groups]]
name = "things"
assets = {json.dumps(assets)}
count = [2, 3]
"""


def config(scene: str, extra: str = "") -> str:
    return f"""
seed = 3
[scene]
file = "{scene}"
[camera]
width = {W}
height = {H}
fx = 70.0
position = [0.0, 1.35, 0.45]
look_at = [0.0, 0.75, 0.0]
up = [0.0, 1.0, 0.0]
[render]
spp = 4
max_depth = 3
[outputs]
object_masks = true
[dataset]
frames = {FRAMES}
{extra}
"""


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """The two datasets: ``(root, out_scene, out_config)``; ``root/scenes/assets`` the meshes, ``root/configs/assets`` decoys."""
    root = tmp_path_factory.mktemp("scene_placement")
    write_shapes(root / "scenes" / "assets")
    # decoys where a wrong resolution (against the config's folder) would find them: other meshes, same names
    (root / "configs" / "assets").mkdir(parents=True)
    for name in SHAPES:
        trimesh.creation.box(extents=[0.1, 0.01, 0.1]).export(root / "configs" / "assets" / f"{name}.ply")
    write(root / "scenes" / "placed.toml", SCENE + placement([f"assets/{n}.ply" for n in SHAPES]))
    write(root / "scenes" / "plain.toml", SCENE)
    write(root / "configs" / "from_scene.toml", config("../scenes/placed.toml"))
    write(root / "other" / "own.toml", config("../scenes/plain.toml", placement([f"../scenes/assets/{n}.ply" for n in SHAPES])))
    outs = root / "out_scene", root / "out_config"
    for cfg, out in zip((root / "configs" / "from_scene.toml", root / "other" / "own.toml"), outs):
        assert main(["dataset", str(cfg), "--out", str(out), "--quiet"]) == 0
    return root, *outs


def _files(out: Path) -> list[Path]:
    """The images, depths, masks and labels (BOP, COCO) of a dataset, relative to it."""
    return sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file() and (
        p.suffix in (".png", ".exr", ".ply") or p.name.startswith(("scene_gt", "scene_camera", "coco_", "models_info"))))


def _meta(out: Path, index: int) -> dict:
    return json.loads((out / "frames" / f"{index:06d}.json").read_text())


def test_a_scene_files_placement_gives_the_bytes_of_the_same_table_in_the_config(folders):
    _, by_scene, by_config = folders
    files = _files(by_scene)
    # every frame's image, depth, masks of each placed object, BOP's and COCO's files, a model per file
    assert len([f for f in files if f.parent.name == "mask_visib"]) >= FRAMES * 3 and Path("scene_gt.json") in files
    assert files == _files(by_config)
    differing = [str(f) for f in files if (by_scene / f).read_bytes() != (by_config / f).read_bytes()]
    assert not differing, differing
    for i in range(FRAMES):
        ours, theirs = _meta(by_scene, i), _meta(by_config, i)
        assert ours["objects"] == theirs["objects"] and ours["placement"] == theirs["placement"]
        assert 2 <= len([n for n in ours["objects"] if n.startswith("things/")]) <= 3


def test_relative_assets_resolve_against_the_scene_files_folder(folders):
    root, by_scene, _ = folders
    used = {o["asset"]["file"] for i in range(FRAMES) for n, o in _meta(by_scene, i)["objects"].items() if n.startswith("things/")}
    assert used and used <= {str((root / "scenes" / "assets" / f"{n}.ply").resolve()) for n in SHAPES}, used


def test_render_image_is_the_datasets_frame_0(folders, tmp_path):
    root, by_scene, _ = folders
    assert main(["image", str(root / "configs" / "from_scene.toml"), "--out", str(tmp_path), "--quiet"]) == 0
    frame = by_scene / "frames"
    # the same seeds (frame 0's), scene and pool: the same image, radiance and ground truth, the same masks of its objects
    for ours, theirs in (("from_scene.png", "000000.png"), ("from_scene.exr", "000000.exr")):
        assert (tmp_path / ours).read_bytes() == (frame / theirs).read_bytes(), ours
    masks = sorted(p.name.split("_")[-1] for p in (tmp_path / "masks").glob("*.png"))
    assert len(masks) >= 3 and masks == sorted(p.name.split("_")[-1] for p in (frame / "masks").glob("000000_*.png"))
    for m in masks:
        assert (tmp_path / "masks" / f"from_scene_{m}").read_bytes() == (frame / "masks" / f"000000_{m}").read_bytes(), m
    meta = json.loads((tmp_path / "from_scene.json").read_text())
    assert meta["objects"] == _meta(by_scene, 0)["objects"] and meta["placement"] == _meta(by_scene, 0)["placement"]


def test_a_configs_placement_replaces_its_scene_files(folders, tmp_path):
    """The placed scene with a config's table of one box: only boxes, from the config's folder."""
    root, _, _ = folders
    cfg = write(root / "configs" / "replaced.toml", config("../scenes/placed.toml", placement(["assets/box.ply"]).replace("[2, 3]", "[1, 1]")))
    assert main(["image", str(cfg), "--out", str(tmp_path), "--quiet"]) == 0
    meta = json.loads(next(tmp_path.rglob("*.json")).read_text())
    placed = {n: o["asset"]["file"] for n, o in meta["objects"].items() if n.startswith("things/")}
    assert placed == {"things/0": str((root / "configs" / "assets" / "box.ply").resolve())}


def test_a_bad_scene_placement_is_one_line_naming_the_scene_file(folders, tmp_path, capsys):
    root, _, _ = folders
    scene = write(root / "scenes" / "bad.toml", SCENE + placement(["assets/nothing.ply"]))
    cfg = write(root / "configs" / "bad.toml", config("../scenes/bad.toml"))
    for argv in (["dataset", str(cfg), "--out", str(tmp_path / "out")], ["image", str(cfg), "--out", str(tmp_path / "out")], ["check", str(cfg)]):
        assert main([*argv, "--quiet"] if argv[0] != "check" else argv) == 2
        captured = capsys.readouterr()
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"{scene.resolve()}: placement.groups[0].assets[0]: "), lines
        assert captured.out == "" and not (tmp_path / "out").exists()
