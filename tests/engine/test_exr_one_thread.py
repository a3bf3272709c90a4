"""EXR textures and environment maps render with one thread.

Mitsuba 3.9.1's own EXR reader never returns when Dr.Jit's pool has one
thread (``render.threads = 1`` or a process confined to one CPU); the scene
builder reads EXR files with the OpenEXR package instead. The render runs in
a subprocess with a time limit, so a regression fails instead of hanging.
The image must equal the two-thread render of the same scene within Monte
Carlo noise of 64 spp (the texture is smooth: 2 % of the mean).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import OpenEXR

from tests.helpers import ROOT, write

SCRIPT = """
import json, sys
import render
f = render.render_frame({"scene": {"file": sys.argv[1]}, "camera": {"width": 16, "height": 12, "fov_deg": 40.0,
    "position": [0.0, 0.0, 3.0], "look_at": [0.0, 0.0, 0.0]}, "render": {"spp": 64, "threads": int(sys.argv[2])}})
print(json.dumps([float(v) for v in f.radiance.mean(axis=(0, 1))]))
"""


def test_exr_texture_and_envmap_render_with_one_thread(tmp_path):
    img = np.zeros((16, 32, 3), np.float32)
    img[..., 0], img[..., 1], img[..., 2] = 0.5, np.linspace(0.0, 1.0, 32)[None, :], 0.25
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {c: img[..., i].copy() for i, c in enumerate("RGB")}) as f:
        f.write(str(tmp_path / "sky.exr"))
    write(tmp_path / "scene.toml", f"""
        [[objects]]
        name = "card"
        shape = "rectangle"
        size = [2.0, 2.0]
        material = {{ type = "diffuse", color = {{ type = "image", file = "{tmp_path / 'sky.exr'}" }} }}
        [[lights]]
        type = "envmap"
        file = "{tmp_path / 'sky.exr'}"
        """)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    means = []
    for threads in (1, 2):
        p = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "scene.toml"), str(threads)],
                           capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr[-2000:]
        means.append(np.array(json.loads(p.stdout.strip().splitlines()[-1])))
    np.testing.assert_allclose(means[0], means[1], rtol=0.02)
    assert means[0][0] > 0.1  # the texture and the sky are really there
