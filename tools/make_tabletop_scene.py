"""scenes/tabletop.toml: the room the tabletop dataset drops the shipped assets into.

The room (a floor and four walls, principled materials the dataset
recolours), the table (``assets/table.glb``, its top 0.625 m high), a key
and a fill light and a dim ambient term. The objects on the table are not
in the scene: ``configs/dataset_tabletop.toml``'s ``[placement]`` drops
them onto it in every frame (docs/placement.md).

Usage
-----
    .venv/bin/python tools/make_tabletop_scene.py [--out scenes/tabletop.toml]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the height of the shipped table's top (m): the placement's region starts above it
TABLE_TOP_M = 0.625


def room(rel: str) -> dict:
    """The fixed part of the scene (``rel``: the assets folder relative to the scene file)."""
    wall = {"type": "principled", "base_color": [0.7, 0.68, 0.62], "roughness": 0.8, "metallic": 0.0}
    floor = {"type": "principled", "base_color": [0.35, 0.3, 0.25], "roughness": 0.5, "metallic": 0.0}
    objects = [
        {"name": "floor", "shape": "rectangle", "size": [6.0, 6.0], "rotation_deg": [-90.0, 0.0, 0.0], "material": floor},
        {"name": "wall_north", "shape": "rectangle", "size": [6.0, 3.0], "position": [0.0, 1.5, -3.0], "material": dict(wall)},
        {"name": "wall_south", "shape": "rectangle", "size": [6.0, 3.0], "position": [0.0, 1.5, 3.0], "rotation_deg": [0.0, 180.0, 0.0],
         "material": dict(wall)},
        {"name": "wall_west", "shape": "rectangle", "size": [6.0, 3.0], "position": [-3.0, 1.5, 0.0], "rotation_deg": [0.0, 90.0, 0.0],
         "material": dict(wall)},
        {"name": "wall_east", "shape": "rectangle", "size": [6.0, 3.0], "position": [3.0, 1.5, 0.0], "rotation_deg": [0.0, -90.0, 0.0],
         "material": dict(wall)},
        {"name": "table", "shape": "asset", "file": f"{rel}/table.glb"},
    ]
    lights = [
        {"name": "key", "type": "point", "position": [0.8, 2.2, 1.0], "intensity": [12.0, 12.0, 12.0], "temperature_k": 4500.0},
        {"name": "fill", "type": "point", "position": [-1.2, 1.8, 0.4], "intensity": [4.0, 4.0, 4.0], "temperature_k": 6500.0},
        {"name": "ambient", "type": "constant", "radiance": [0.05, 0.05, 0.05]},
    ]
    return {"objects": objects, "lights": lights}


def tabletop_scene(out: Path) -> None:
    """Write the scene file ``out``: the room, the table and the lights."""
    import os

    import tomli_w

    from render.io.atomic import write_text

    table = room(os.path.relpath(ROOT / "assets", out.parent))
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ("# Made by tools/make_tabletop_scene.py: the room, the shipped table and the lights; configs/dataset_tabletop.toml\n"
              "# drops the shipped assets onto the table in every frame ([placement], docs/placement.md).\n\n")
    write_text(out, header + tomli_w.dumps(table))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "scenes" / "tabletop.toml")
    args = ap.parse_args()
    tabletop_scene(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
