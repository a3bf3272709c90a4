"""A keyframed glTF asset in a sequence: each frame poses the instance where a still frame of that pose puts it.

Frame k of the sequence is the instant k / fps; with keyframes at those very
instants the asset must be exactly there: the frame's planar depth equals
that of a single-frame render with the asset placed at the keyframe's pose
(to float32 rounding of the instance transform, 1e-5 relative; ids on all
but a few edge pixels), and the JSON's ``t_m2c`` is the camera times the
keyframe position to 1e-9.
"""

from __future__ import annotations

import json

import numpy as np

from render.api import load_config, render_frame
from render.cli import main
from tests.helpers import read_exr, write
from tests.scene.gltf_builder import Builder, box

POSES = [([-0.3, 0.0, 0.0], [0.0, 10.0, 0.0]), ([0.25, 0.1, 0.2], [15.0, 50.0, -5.0])]
CAMERA = {"width": 64, "height": 48, "fx": 60.0, "position": [0.0, 0.4, 3.5], "look_at": [0.0, 0.0, 0.0]}


def test_keyframed_asset_is_where_a_still_frame_puts_it(tmp_path):
    b = Builder()
    positions, faces = box()
    b.node(name="box", mesh=b.mesh(positions, faces), scale=[0.8, 0.5, 0.6])
    b.save(tmp_path / "a.glb")
    write(tmp_path / "scene.toml", '[[objects]]\nname = "a"\nshape = "asset"\nfile = "a.glb"\n'
          '[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
    keys = "".join(f"[[sequence.objects.a]]\ntime_s = {k * 0.1}\nposition = {p}\nrotation_deg = {r}\n" for k, (p, r) in enumerate(POSES))
    config = write(tmp_path / "seq.toml", f'[scene]\nfile = "scene.toml"\n[camera]\nwidth = 64\nheight = 48\nfx = 60.0\n'
                   f'[render]\nspp = 1\n[sequence]\nfps = 10.0\nframes = 2\ninterpolation = "linear"\n'
                   f'[[sequence.camera]]\ntime_s = 0.0\nposition = {CAMERA["position"]}\nlook_at = {CAMERA["look_at"]}\n' + keys)
    out = tmp_path / "out"
    assert main(["sequence", str(config), "--out", str(out), "--quiet"]) == 0
    for k, (p, r) in enumerate(POSES):
        still = write(tmp_path / f"still{k}.toml", f'[[objects]]\nname = "a"\nshape = "asset"\nfile = "a.glb"\nposition = {p}\n'
                      f'rotation_deg = {r}\n[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
        want = render_frame(load_config({"scene": {"file": str(still)}, "camera": CAMERA, "render": {"spp": 1}}))
        got = read_exr(out / "frames" / f"{k:06d}.exr")
        ids = got["mask.ID"].astype(np.uint32)
        both = (ids == 1) & (want.ground_truth["id"] == 1)
        assert both.sum() > 100 and np.mean(ids == want.ground_truth["id"]) > 0.995
        np.testing.assert_allclose(got["Z"][both], want.ground_truth["Z"][both], rtol=1e-5)
        meta = json.loads((out / "frames" / f"{k:06d}.json").read_text())
        np.testing.assert_allclose(meta["objects"]["a"]["t_m2c"], want.metadata["objects"]["a"]["t_m2c"], atol=1e-9)
