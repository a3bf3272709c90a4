"""docs/placement.md's picture: a physics heap in a bin beside a scatter on a table top, rendered.

The test meshes (tests/placement/shapes.py) are placed by
``render.placement`` (frame ``--frame`` of seed 0), written into a scene file
as ``shape = "asset"`` objects (:meth:`render.placement.place.Placed.scene_object`)
with a colour each, and rendered with ``render.render_frame``; the two
renders go side by side into ``docs/images/placement.png``.

Usage
-----
    .venv/bin/python tools/placement_figure.py [--spp 64] [--frame 0]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

COLOURS = [[0.7, 0.15, 0.1], [0.15, 0.4, 0.7], [0.8, 0.6, 0.1], [0.2, 0.55, 0.25], [0.55, 0.25, 0.6], [0.75, 0.75, 0.72]]


def scene_file(folder: Path, fixed: list[dict], placed, name: str) -> Path:
    import tomli_w

    objects = list(fixed)
    for k, o in enumerate(placed):
        objects.append({**o.scene_object(), "material": {"type": "plastic", "color": COLOURS[k % len(COLOURS)]}})
    lights = [{"type": "constant", "radiance": [0.25, 0.25, 0.25]},
              {"type": "point", "position": [0.6, 1.8, 0.9], "intensity": [6.0, 6.0, 6.0]}]
    path = folder / f"{name}.toml"
    path.write_text(tomli_w.dumps({"objects": objects, "lights": lights}))
    return path


def main() -> int:
    import numpy as np
    import trimesh
    from PIL import Image

    import render
    from render.placement.place import load_placement, place
    from render.scene.loader import load_scene
    from tests.placement.shapes import bin_walls, write_shapes

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--frame", type=int, default=0)
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="placement-figure-"))
    write_shapes(folder / "assets")
    walls = trimesh.util.concatenate(bin_walls(floor_y_m=0.5))
    walls.unmerge_vertices()  # flat faces: Mitsuba smooths the normals of shared vertices
    (folder / "bin.ply").write_bytes(trimesh.exchange.ply.export_ply(walls, vertex_normal=False))
    wood = {"type": "diffuse", "color": [0.45, 0.32, 0.2], "two_sided": True}
    floor = {"name": "floor", "shape": "rectangle", "size": [6.0, 6.0], "rotation_deg": [-90.0, 0.0, 0.0], "material": {"color": [0.5, 0.5, 0.5]}}
    bin_obj = {"name": "bin", "shape": "mesh", "file": str(folder / "bin.ply"), "material": wood}
    table = {"name": "table", "shape": "box", "size": [0.8, 0.05, 0.6], "position": [0.0, 0.475, 0.0], "material": wood}
    group = {"name": "parts", "assets": "assets/*.ply", "count": [16, 16], "scale": [0.8, 1.0]}
    heap = {"method": "physics", "support": "bin", "region": {"min": [-0.1, 0.68, -0.1], "max": [0.1, 1.7, 0.1]}, "groups": [group]}
    spread = {"method": "scatter", "support": "table", "region": {"min": [-0.38, 0.45, -0.28], "max": [0.38, 0.55, 0.28]},
              "groups": [group]}
    images = []
    views = {"heap": ([0.3, 1.05, 0.38], [0.0, 0.53, 0.0]), "scatter": ([0.75, 1.25, 1.0], [0.0, 0.45, 0.0])}
    for name, table_, support in (("heap", heap, bin_obj), ("scatter", spread, table)):
        base = load_scene(scene_file(folder, [floor, support], [], f"{name}_empty"))
        arr = place(load_placement(table_, folder / "config.toml", base), 0, args.frame)
        path = scene_file(folder, [floor, support], arr.objects, name)
        config = {"scene": {"file": str(path)}, "render": {"spp": args.spp},
                  "camera": {"width": 480, "height": 360, "fov_deg": 40.0, "position": views[name][0], "look_at": views[name][1]}}
        images.append(render.render_frame(config).image)
        print(name, arr.report)
    out = ROOT / "docs" / "images" / "placement.png"
    Image.fromarray(np.concatenate(images, axis=1)).save(out)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
