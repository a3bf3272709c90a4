"""Bad ``[placement]`` input: one line naming the file and the key, before anything is simulated or written."""

from __future__ import annotations

import copy
import importlib.util
import subprocess
import sys

import pytest

from render.errors import ConfigError
from render.placement.config import Placement, PlacementError
from render.placement.place import load_placement, place
from tests.placement.shapes import COARSE

GOOD = {"method": "physics", "support": "table", "region": {"min": [-0.2, 0.8, -0.2], "max": [0.2, 1.2, 0.2]},
        "decomposition": COARSE, "groups": [{"name": "g", "assets": ["assets/box.ply", "assets/sphere.ply"], "count": [2, 3]}]}


def edited(path: str, value):
    table = copy.deepcopy(GOOD)
    node, keys = table, path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    if value is None:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return table


BAD = [
    ("method", "drop", "placement.method: "),
    ("support", None, "placement.support: required for method = 'physics'"),
    ("region.max", [0.2, 0.7, 0.2], "placement.region.max: must exceed min on every axis (y: 0.7 <= 0.8)"),
    ("groups.0.count", [3, 2], "placement.groups[0].count: [lo, hi] needs lo <= hi"),
    ("groups.0.count", [0, 0], "placement.groups[0].count: places no object"),
    ("groups.0.name", "a/b", "placement.groups[0].name: must be a plain name"),
    ("groups.0.weights", [1.0], "placement.groups[0].weights: one weight per asset file: 2 files, 1 weights"),
    ("groups.0.scale", [2.0, 1.0], "placement.groups[0].scale: [lo, hi] needs lo <= hi"),
    ("groups.0.upright", False, "placement.groups[0].upright: applies to method = 'scatter'"),
    ("groups.0.colour", 1, "placement.groups[0].colour: unknown key"),
    ("settle_s", -1.0, "placement.settle_s: must be > 0"),
    ("unsettled", "ignore", "placement.unsettled: "),
    ("rest_window_s", 5.0, "placement.rest_window_s: must be shorter than settle_s"),
]


@pytest.mark.parametrize("key, value, expect", BAD, ids=[f"{k}={v}" for k, v, _ in BAD])
def test_schema(key, value, expect, table_scene, asset_dir):
    path = asset_dir / "config.toml"
    with pytest.raises(ConfigError) as e:
        load_placement(edited(key, value), path, table_scene)
    assert len(e.value.lines) == 1 and e.value.lines[0].startswith(f"{path}: {expect}"), e.value.lines


def test_physics_keys_on_a_scatter(table_scene, asset_dir):
    table = dict(GOOD, method="scatter")
    with pytest.raises(ConfigError, match=r"placement\.decomposition: applies to method = 'physics'"):
        load_placement(table, asset_dir / "c.toml", table_scene)


FILE_BAD = [
    ("groups.0.assets", "assets/*.glb", "placement.groups[0].assets: matches no file ("),
    ("groups.0.assets", ["assets/box.ply", "assets/nothing.ply"], "placement.groups[0].assets[1]: no such file "),
    ("support", "chair", "placement.support: no object named 'chair' in the scene (objects: 'table')"),
    ("region", {"min": [1.0, 0.8, 1.0], "max": [1.2, 1.0, 1.2]}, "placement.region: does not lie above support 'table': the vertical through its centre (x = 1.1, z = 1.1) misses it"),
    ("region", {"min": [-0.2, 0.6, -0.2], "max": [0.2, 1.0, 0.2]}, "placement.region: does not lie above support 'table': its bottom (y = 0.6 m) is below the support's top surface there (y = 0.75 m)"),
    ("region", {"min": [-0.2, 0.8, -0.2], "max": [0.2, 0.83, 0.2]},
     "placement.groups[0].assets: the smallest asset (0.05 m across at scale 1) does not fit the start region (its smallest side 0.03 m)"),
    ("groups.0.count", [500, 600], "placement.region: cannot hold the groups' largest counts"),
    ("groups.0.repeat", False, "placement.groups[0].count: 3 objects without repeat need as many files; assets has 2"),
]


@pytest.mark.parametrize("key, value, expect", FILE_BAD, ids=[f"{k}={v}" for k, v, _ in FILE_BAD])
def test_files_and_scene(key, value, expect, table_scene, asset_dir, cache_dir):
    """A region 0.03 m tall holds no 0.05 m ball; 600 of them fill 61 % of 0.064 m^3: no draw can fit them."""
    path = asset_dir / "config.toml"
    with pytest.raises(ConfigError) as e:
        load_placement(edited(key, value), path, table_scene, cache_dir=cache_dir)
    assert len(e.value.lines) == 1 and e.value.lines[0].startswith(f"{path}: {expect}"), e.value.lines


def test_a_broken_asset_names_its_file_and_key(table_scene, asset_dir, cache_dir):
    (asset_dir / "broken.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\n")
    table = edited("groups.0.assets", ["assets/box.ply", "broken.ply"])
    with pytest.raises(ConfigError) as e:
        load_placement(table, asset_dir / "config.toml", table_scene, cache_dir=cache_dir)
    assert e.value.lines[0].startswith(f"{asset_dir / 'config.toml'}: placement.groups[0].assets[1]: '{asset_dir / 'broken.ply'}': ")


@pytest.mark.parametrize("outcome", ["nothing", "error"])
def test_a_mesh_that_cannot_be_decomposed(outcome, table_scene, asset_dir, tmp_path, monkeypatch):
    """CoACD returning no part, or failing: the asset's key and file in one line (a fresh cache, so CoACD runs)."""
    import coacd

    def run(*a, **k):
        if outcome == "error":
            raise RuntimeError("manifold check failed")
        return []

    monkeypatch.setattr(coacd, "run_coacd", run)
    with pytest.raises(ConfigError) as e:
        load_placement(edited("groups.0.assets", ["assets/torus.ply"]), asset_dir / "config.toml", table_scene, cache_dir=tmp_path)
    why = "CoACD: manifold check failed" if outcome == "error" else "CoACD found no part with volume"
    assert e.value.lines == [f"{asset_dir / 'config.toml'}: placement.groups[0].assets[0] ('torus.ply'): "
                             f"the mesh cannot be decomposed into convex parts ({why})"]
    assert not list(tmp_path.rglob("*.obj"))  # nothing cached


def test_objects_still_moving_at_the_time_limit(table_scene, asset_dir, cache_dir):
    """0.3 s is too short for a 0.4 m fall (0.29 s) and coming to rest: refused by default, rendered and reported when asked."""
    table = edited("settle_s", 0.3)
    table["rest_window_s"] = 0.1
    path = asset_dir / "config.toml"
    with pytest.raises(PlacementError) as e:
        place(load_placement(table, path, table_scene, cache_dir=cache_dir), 0, 0)
    assert len(e.value.lines) == 1
    assert e.value.lines[0].startswith(f"{path}: placement.settle_s: frame 0: ") and "still moving after 0.3 s" in e.value.lines[0]
    table["unsettled"] = "render"
    arr = place(load_placement(table, path, table_scene, cache_dir=cache_dir), 0, 0)
    assert arr.report["settled"] is False and arr.report["moving"] and arr.report["time_s"] == pytest.approx(0.3)


def test_objects_that_fall_off_are_named(asset_dir, cache_dir):
    """A ball dropped onto a narrow plank tilted 15 degrees rolls off its end: refused, or left out of the frame."""
    from render.scene.description import Scene

    plank = Scene.model_validate({"objects": [{"name": "plank", "shape": "box", "size": [1.0, 0.02, 0.03], "position": [0, 0.5, 0],
                                               "rotation_deg": [0, 0, 15]}]})
    table = {"method": "physics", "support": "plank", "region": {"min": [-0.1, 0.6, -0.05], "max": [0.1, 0.8, 0.05]},
             "settle_s": 3.0, "groups": [{"name": "ball", "assets": ["assets/sphere.ply"], "count": [1, 1]}]}
    path = asset_dir / "config.toml"
    with pytest.raises(PlacementError, match=r"placement\.region: frame 0: 1 object\(s\) fell off the support 'plank' \(ball/0\)"):
        place(load_placement(table, path, plank, cache_dir=cache_dir), 0, 0)
    table["unsettled"] = "render"
    arr = place(load_placement(table, path, plank, cache_dir=cache_dir), 0, 0)
    assert arr.objects == [] and arr.report["fallen"] == ["ball/0"]


def test_the_missing_extra_is_named(table_scene, asset_dir, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pybullet" else real(name, *a))
    with pytest.raises(ConfigError) as e:
        load_placement(GOOD, asset_dir / "config.toml", table_scene)
    assert e.value.lines == [f"{asset_dir / 'config.toml'}: placement.method: 'physics' needs the placement extra (pybullet not installed): "
                             "pip install -e '.[placement]' (make test installs it)"]


def test_the_schema_alone_imports_no_engine():
    """Validating the table imports neither PyBullet nor CoACD (a config check stays quick)."""
    code = ("import sys; from render.placement.config import Placement; from render.placement import place; "
            f"Placement.model_validate({GOOD!r}); print(sorted(m for m in ('pybullet', 'coacd', 'fcl') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]" and out.stderr == ""
    assert Placement.model_validate(GOOD).method == "physics"
