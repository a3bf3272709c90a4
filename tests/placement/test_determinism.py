"""Same config and seed, two processes, frames in two orders: byte-identical poses (physics and scatter)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.helpers import ROOT

SCRIPT = r"""
import hashlib, json, sys
from pathlib import Path
from render.placement.place import load_placement, place
from render.scene.description import Scene
from tests.placement.shapes import COARSE
folder, cache, order = Path(sys.argv[1]), sys.argv[2], [int(f) for f in sys.argv[3].split(",")]
scene = Scene.model_validate({"objects": [{"name": "table", "shape": "box", "size": [1.2, 0.05, 0.9], "position": [0.0, 0.725, 0.0]}]})
group = {"name": "g", "assets": ["assets/box.ply", "assets/cylinder.ply", "assets/ell.ply"], "count": [4, 6]}
tables = {
    "physics": {"method": "physics", "support": "table", "region": {"min": [-0.15, 0.8, -0.15], "max": [0.15, 1.1, 0.15]},
                "decomposition": COARSE, "groups": [group]},
    "scatter": {"method": "scatter", "support": "table", "region": {"min": [-0.3, 0.7, -0.3], "max": [0.3, 0.8, 0.3]}, "groups": [group]},
}
out = {}
for name, table in tables.items():
    plan = load_placement(table, folder / "config.toml", scene, cache_dir=cache)
    for frame in order:
        arr = place(plan, 11, frame)
        h = hashlib.sha256()
        for o in arr.objects:
            h.update(o.name.encode() + o.file.name.encode() + o.pose.tobytes() + repr(o.scale).encode())
        out[f"{name}/{frame}"] = h.hexdigest()
print(json.dumps(out, sort_keys=True))
"""


def run(asset_dir, cache_dir, order: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(asset_dir), str(cache_dir), order], capture_output=True, text=True, env=env, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # quiet: no PyBullet banner
    return json.loads(done.stdout)


def test_two_processes_two_orders(asset_dir, cache_dir):
    a = run(asset_dir, cache_dir, "0,1")
    b = run(asset_dir, cache_dir, "1,0")
    assert a == b
    assert len(set(a.values())) == 4  # every frame and method its own arrangement
