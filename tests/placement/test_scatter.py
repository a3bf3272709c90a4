"""Scatter placement: no two exact render meshes touch, over 100 frames; upright objects stand on the table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from render.placement.config import PlacementError
from render.placement.place import load_placement, place
from render.placement.scatter import GAP_M
from tests.placement.shapes import world_mesh

TOP_Y = 0.75  # the table fixture's top face


def on_table(**group) -> dict:
    return {"method": "scatter", "support": "table", "region": {"min": [-0.3, 0.7, -0.25], "max": [0.3, 0.8, 0.25]},
            "groups": [{"name": "things", "assets": "assets/*.ply", "count": [6, 12], **group}]}


def in_box(**group) -> dict:
    return {"method": "scatter", "region": {"min": [-0.2, 0.0, -0.2], "max": [0.2, 0.3, 0.2]},
            "groups": [{"name": "free", "assets": "assets/*.ply", "count": [8, 12], **group}]}


def collisions(arr) -> int:
    """Pairs of placed render meshes (read by trimesh from their files) that python-fcl finds in contact, through trimesh's own manager."""
    manager = trimesh.collision.CollisionManager()
    for o in arr.objects:
        manager.add_object(o.name, world_mesh(o))
    hit, pairs = manager.in_collision_internal(return_names=True)
    return len(pairs)


@pytest.mark.parametrize("table", [on_table(), on_table(upright=False), in_box(), in_box(upright=False)],
                         ids=["table-upright", "table-free", "box-upright", "box-free"])
def test_no_collision_in_100_frames(table, table_scene, asset_dir):
    plan = load_placement(table, asset_dir / "config.toml", table_scene)
    total = placed = 0
    for frame in range(25):  # 4 set-ups x 25 frames = 100 frames
        arr = place(plan, 3, frame)
        placed += len(arr.objects)
        total += collisions(arr)
    assert total == 0 and placed >= 25 * 6


def test_the_check_sees_a_collision(table_scene, asset_dir):
    """Negative control: a copy of an object at its pose is one collision to the checker."""
    arr = place(load_placement(on_table(count=[2, 2]), asset_dir / "config.toml", table_scene), 0, 0)
    assert collisions(arr) == 0
    arr.objects.append(dataclasses.replace(arr.objects[0], name="twin"))
    assert collisions(arr) == 1


def test_upright_objects_stand_on_the_table(table_scene, asset_dir):
    """Upright: the asset's +y stays world +y (a turn about the table's normal); the lowest point is GAP_M above the top."""
    plan = load_placement(on_table(), asset_dir / "config.toml", table_scene)
    for frame in range(5):
        for o in place(plan, 1, frame).objects:
            assert np.allclose(o.pose[:3, :3] @ [0, 1, 0], [0, 1, 0], atol=1e-12)
            bottom = world_mesh(o).bounds[0][1]
            assert bottom == pytest.approx(TOP_Y + GAP_M, abs=1e-9)  # float64 arithmetic on metre values
            x, z = world_mesh(o).bounds.mean(axis=0)[[0, 2]]
            assert -0.3 <= x <= 0.3 and -0.25 <= z <= 0.25


def test_free_objects_stay_in_the_region(table_scene, asset_dir):
    plan = load_placement(in_box(upright=False), asset_dir / "config.toml", table_scene)
    for o in place(plan, 2, 0).objects:
        lo, hi = world_mesh(o).bounds
        assert np.all(lo >= [-0.2, 0.0, -0.2]) and np.all(hi <= [0.2, 0.3, 0.2])


def test_a_full_region_is_refused(table_scene, asset_dir):
    table = on_table(count=[200, 200])
    table["max_tries"] = 20
    plan = load_placement(table, asset_dir / "config.toml", table_scene)
    with pytest.raises(PlacementError) as e:
        place(plan, 0, 0)
    assert str(e.value).startswith(f"{asset_dir / 'config.toml'}: placement.region: cannot hold 200 objects: no free pose for things/")


def test_same_seed_same_poses_any_order(table_scene, asset_dir):
    plan = load_placement(on_table(), asset_dir / "config.toml", table_scene)
    forward = [place(plan, 5, f) for f in range(4)]
    backward = [place(plan, 5, f) for f in reversed(range(4))][::-1]
    for a, b in zip(forward, backward):
        assert [o.name for o in a.objects] == [o.name for o in b.objects]
        assert all(np.array_equal(x.pose, y.pose) and x.file == y.file for x, y in zip(a.objects, b.objects))
    assert not np.array_equal(forward[0].objects[0].pose, forward[1].objects[0].pose)  # frames differ


def test_a_placed_object_as_a_scene_object(table_scene, asset_dir):
    """The scene format's own transform of scene_object() (rotation_deg, scale, position) is the placed to_world."""
    from render.scene.description import Scene

    arr = place(load_placement(on_table(upright=False, scale=[0.5, 1.5]), asset_dir / "config.toml", table_scene), 4, 0)
    scene = Scene.model_validate({"objects": [o.scene_object() for o in arr.objects]})
    for o, obj in zip(arr.objects, scene.objects):
        assert obj.shape == "asset" and obj.name == o.name
        assert np.allclose(obj.to_world(), o.to_world(), rtol=0, atol=1e-12)
