"""``split = true`` (one object per mesh node) and a glTF file as the whole scene.

A split asset must render the very same surfaces as the whole asset (planar
depth equal to float32 rounding, 1e-5 relative; the union of the nodes'
ids is the whole asset's mask), each node under its own id and name
``<asset>/<node>``, and each node's pose in the JSON must be the camera
times the asset's placement times the node's model frame (the node's
``T R S`` chain composed by the test, made rigid by scipy's polar
decomposition, to 1e-9). A glTF as
the scene: one object per mesh node named by the node, placed where the
node is (the same depth as the file as one asset), and its
KHR_lights_punctual lights in our units: candela and lux / 683 lm/W times
the colour, a spot's cone angles in degrees, directions along the node's
-z axis.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from render.api import load_config, render_frame
from render.scene.gltf_scene import gltf_scene_table
from render.scene.loader import load_scene
from tests.helpers import write
from tests.scene.gltf_builder import Builder, box

CAMERA = {"width": 64, "height": 48, "fx": 70.0, "position": [0.5, 1.2, 4.5], "look_at": [0.0, 0.0, 0.0]}
NODES = {"body": ([0.0, 0.0, 0.0], Rotation.from_euler("z", 20, degrees=True).as_quat(), [1.0, 0.5, 0.8]),
         "lid": ([0.0, 0.7, 0.0], Rotation.from_euler("y", -35, degrees=True).as_quat(), [0.9, 0.3, 0.9])}
PLACE = ([0.2, -0.1, 0.3], [0.0, 30.0, 10.0], 1.5)


def asset_file(folder):
    b = Builder()
    positions, faces = box()
    mesh = b.mesh(positions, faces)
    body = b.node(name="body", mesh=mesh, translation=NODES["body"][0], rotation=NODES["body"][1].tolist(), scale=NODES["body"][2])
    b.node(parent=body, name="lid", mesh=mesh, translation=NODES["lid"][0], rotation=NODES["lid"][1].tolist(), scale=NODES["lid"][2])
    return b


def render(folder, split: bool):
    p, r, s = PLACE
    write(folder / f"s{int(split)}.toml", f'[[objects]]\nname = "thing"\nshape = "asset"\nfile = "a.glb"\nposition = {p}\n'
          f'rotation_deg = {r}\nscale = {s}\nsplit = {str(split).lower()}\n[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
    return render_frame(load_config({"scene": {"file": str(folder / f"s{int(split)}.toml")}, "camera": CAMERA, "render": {"spp": 1}}))


def test_split_nodes_are_objects_of_their_own(tmp_path):
    asset_file(tmp_path).save(tmp_path / "a.glb")
    whole, split = render(tmp_path, False), render(tmp_path, True)
    names = list(split.metadata["objects"])
    assert names == ["thing/body", "thing/lid"]
    ids_w, ids_s = whole.ground_truth["id"], split.ground_truth["id"]
    assert set(np.unique(ids_s)) == {0, 1, 2}
    assert np.mean((ids_w > 0) == (ids_s > 0)) > 0.995
    both = (ids_w > 0) & (ids_s > 0)
    np.testing.assert_allclose(split.ground_truth["Z"][both], whole.ground_truth["Z"][both], rtol=1e-5)
    R, t = (np.asarray(split.metadata["camera"][k], float) for k in ("R", "t"))
    p, r, s = PLACE
    place = np.eye(4)
    place[:3, :3] = Rotation.from_euler("xyz", r, degrees=True).as_matrix() * s
    place[:3, 3] = p
    def trs(t, q, scale):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = Rotation.from_quat(q).as_matrix() @ np.diag(scale), t
        return m

    def model_frame(m):  # the node's frame made rigid: the rotation of scipy's polar decomposition
        out = m.copy()
        out[:3, :3] = polar(m[:3, :3])[0]
        return out

    body = model_frame(trs(*NODES["body"]))
    lid = model_frame(trs(*NODES["body"]) @ trs(*NODES["lid"]))
    for name, frame in (("thing/body", body), ("thing/lid", lid)):
        m = place @ frame
        entry = split.metadata["objects"][name]
        np.testing.assert_allclose(entry["R_m2c"], R @ m[:3, :3] / s, atol=1e-9)
        np.testing.assert_allclose(entry["t_m2c"], R @ m[:3, 3] + t, atol=1e-9)
        assert entry["asset"]["node"] == name.split("/")[1]


LIGHTS = [{"type": "point", "color": [1.0, 0.5, 0.25], "intensity": 683.0 * 2},
          {"type": "spot", "intensity": 100.0, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}},
          {"type": "directional", "color": [0.2, 0.4, 1.0], "intensity": 3.0}]


def test_a_gltf_as_the_whole_scene(tmp_path):
    b = asset_file(tmp_path)
    b.g.extensions = {"KHR_lights_punctual": {"lights": LIGHTS}}
    b.g.extensionsUsed = ["KHR_lights_punctual"]
    turn = Rotation.from_euler("x", -60, degrees=True)  # the node's -z turned towards -y
    for k in range(3):
        b.node(name=f"light{k}", translation=[0.0, 2.0, float(k)], rotation=turn.as_quat().tolist(),
               extensions={"KHR_lights_punctual": {"light": k}})
    b.save(tmp_path / "scene.glb")
    scene = load_scene(tmp_path / "scene.glb")
    assert [o["name"] for o in gltf_scene_table(tmp_path / "scene.glb")["objects"]] == ["body", "lid"]
    assert [o.name for o in scene.objects] == ["body", "lid"]
    down = (turn.as_matrix() @ [0.0, 0.0, -1.0]).tolist()
    point, spot, sun = scene.lights
    np.testing.assert_allclose(point.intensity, [2.0, 1.0, 0.5])
    np.testing.assert_allclose(point.position, [0.0, 2.0, 0.0])
    np.testing.assert_allclose(spot.intensity, [100.0 / 683.0] * 3)
    np.testing.assert_allclose(np.subtract(spot.look_at, spot.position), down, atol=1e-12)
    assert (spot.cutoff_deg, spot.beam_width_deg) == (math.degrees(0.5), math.degrees(0.2))
    np.testing.assert_allclose(sun.irradiance, np.array([0.2, 0.4, 1.0]) * 3.0 / 683.0)
    np.testing.assert_allclose(sun.direction, down, atol=1e-12)
    frame = render_frame(load_config({"scene": {"file": str(tmp_path / "scene.glb")}, "camera": CAMERA, "render": {"spp": 1}}))
    asset_file(tmp_path).save(tmp_path / "a.glb")
    write(tmp_path / "one.toml", '[[objects]]\nshape = "asset"\nfile = "a.glb"\n')
    one = render_frame(load_config({"scene": {"file": str(tmp_path / "one.toml")}, "camera": CAMERA, "render": {"spp": 1}}))
    assert list(frame.metadata["objects"]) == ["body", "lid"]
    hit = (frame.ground_truth["id"] > 0) & (one.ground_truth["id"] > 0)
    assert hit.sum() > 200 and np.mean((frame.ground_truth["id"] > 0) == (one.ground_truth["id"] > 0)) > 0.995
    np.testing.assert_allclose(frame.ground_truth["Z"][hit], one.ground_truth["Z"][hit], rtol=1e-5)
