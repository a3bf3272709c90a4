"""An asset moved between frames (``Engine.set_objects``) or within one (``velocity_mps``) renders where a fresh load puts it.

The asset is a box plus an emissive quad (the part Mitsuba cannot instance:
it is a world-space mesh of its own, moved with the object). Re-posed
through ``mi.traverse``, the ground truth (Z, ids) must equal that of a
scene loaded at the new pose, to float32 rounding of the instance
transform (1e-5 relative in Z; ids on all but a few edge pixels), and the
box stays the ``instance`` whose ``to_world`` changed: it exposes no
vertices to rewrite.
"""

from __future__ import annotations

import numpy as np

from render.config import validate_frame
from render.engine.asset_builder import emitter_key, mesh_key, world_part_instance
from tests.helpers import engine, write
from tests.scene.gltf_builder import Builder, box, quad

CAMERA = {"width": 64, "height": 48, "fx": 60.0, "position": [0.0, 0.6, 4.0], "look_at": [0.0, 0.0, 0.0]}


def scene(tmp_path, position, rotation, velocity=(0.0, 0.0, 0.0)):
    if not (tmp_path / "a.glb").exists():
        b = Builder()
        positions, faces = box()
        b.node(name="box", mesh=b.mesh(positions, faces))
        qp, qf, quv = quad(0.6)
        lamp = b.material(emissiveFactor=[3.0, 2.0, 1.0])
        b.node(name="lamp", mesh=b.mesh(qp, qf, material=lamp, TEXCOORD_0=quv), translation=[0.0, 0.0, 0.6])
        b.save(tmp_path / "a.glb")
    path = write(tmp_path / f"s_{abs(hash((tuple(position), tuple(rotation), tuple(velocity))))}.toml",
                 f'[[objects]]\nname = "a"\nshape = "asset"\nfile = "a.glb"\nposition = {list(position)}\nrotation_deg = {list(rotation)}\n'
                 f'velocity_mps = {list(velocity)}\n[[lights]]\ntype = "constant"\nradiance = [0.5, 0.5, 0.5]\n')
    return validate_frame(path, {"scene": {"file": str(path)}, "camera": CAMERA, "render": {"spp": 1}})


def test_set_objects_moves_the_instance_and_its_emissive_part(tmp_path):
    start, moved = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), ([0.4, -0.1, 0.3], [10.0, 35.0, -5.0])
    e = engine(scene(tmp_path, *start))
    target = scene(tmp_path, *moved).scene
    e.set_objects({1: (target.objects[0], target.material_of(target.objects[0]))})
    got = e.ground_truth()
    want = engine(scene(tmp_path, *moved)).ground_truth()
    assert np.mean(got["id"] == want["id"]) > 0.995
    both = (got["id"] == 1) & (want["id"] == 1)
    assert both.sum() > 200
    np.testing.assert_allclose(got["Z"][both], want["Z"][both], rtol=1e-5)
    # the instance's one traversable parameter is its pose: the group's meshes are not rewritten
    assert [k for k in e.mi.traverse(e.scene).keys() if k.startswith("obj1.")] == ["obj1.to_world"]


def test_the_emissive_part_moves_with_the_instance(tmp_path):
    """The lamp's radiance lands where a fresh load puts it: the beauty images agree (same seed)."""
    moved = ([0.3, 0.2, 0.0], [0.0, 40.0, 0.0])
    e = engine(scene(tmp_path, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]))
    target = scene(tmp_path, *moved).scene
    e.set_objects({1: (target.objects[0], target.material_of(target.objects[0]))})
    fresh = engine(scene(tmp_path, *moved))
    a, b = e.radiance([4], [3]), fresh.radiance([4], [3])
    lamp = np.all(b > [2.0, 1.5, 0.5], axis=2)
    assert lamp.sum() > 20
    assert np.mean(np.all(np.abs(a - b) < 1e-3, axis=2)) > 0.99


def test_a_moving_asset_is_posed_by_its_velocity(tmp_path):
    """With velocity_mps the instance's to_world and the emissive part's vertices follow position + v t (time slices)."""
    loaded = scene(tmp_path, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], velocity=[0.5, 0.0, 0.0])
    e = engine(loaded, exposure_s=0.0)
    lamp0 = np.asarray(e.mi.traverse(e.scene)["obj1_emitter0.vertex_positions"], np.float64).reshape(-1, 3)
    e.moving.set_time(0.4)
    params = e.mi.traverse(e.scene)
    np.testing.assert_allclose(np.asarray(params["obj1.to_world"].matrix, np.float64).reshape(4, 4)[:3, 3], [0.2, 0.0, 0.0], atol=1e-7)
    lamp = np.asarray(params["obj1_emitter0.vertex_positions"], np.float64).reshape(-1, 3)
    np.testing.assert_allclose(lamp, lamp0 + [0.2, 0.0, 0.0], atol=1e-6)


def test_emitter_ids_name_their_object():
    assert world_part_instance(emitter_key(12, 3)) == 12 and world_part_instance(mesh_key(12, 3)) == 12
    assert world_part_instance("obj12") == 0 and world_part_instance("obj12_part0") == 0
