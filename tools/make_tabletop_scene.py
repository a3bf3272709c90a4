"""scenes/tabletop.toml: the shipped assets dropped onto the shipped table by ``render.placement``, in a room.

The room (a floor and four walls, principled materials the dataset
recolours), the table (``assets/table.glb``, its top 0.625 m high), a key
and a fill light and a dim ambient term are fixed; ``--count`` objects
drawn from the small shipped assets (no tray, slab or football: they would
cover the table) are dropped from a region above the table top with
``method = "physics"`` (PyBullet, CoACD parts cached on disk), frame
``--frame`` of seed ``--seed``, and written as ``shape = "asset"`` objects
named ``targets/<k>`` (:meth:`render.placement.place.Placed.scene_object`),
the names the contract gives a placed group.

``render dataset`` does not yet redo a ``[placement]`` per frame, so
``configs/dataset_tabletop.toml`` renders this one arrangement under
randomised lights, room materials and views (docs/placement.md).

Usage
-----
    .venv/bin/python tools/make_tabletop_scene.py [--count 10] [--seed 0] [--frame 0] [--out scenes/tabletop.toml]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the shipped assets small enough to lie several to a table (docs/assets.md)
TABLETOP_ASSETS = ["blob_000.glb", "blob_001.glb", "blob_002.glb", "domino.glb", "jenga_block.glb", "mug.glb", "ring.glb"]
TABLE_TOP_M = 0.625
#: where the start poses lie: over the middle of the 1.5 m x 1.0 m table top
REGION = {"min": [-0.4, TABLE_TOP_M + 0.03, -0.28], "max": [0.4, TABLE_TOP_M + 0.35, 0.28]}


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


def placement_table(count: int, rel: str) -> dict:
    """The ``[placement]`` table of the drop (the DESIGN.md contract's keys)."""
    return {"method": "physics", "support": "table", "region": REGION, "settle_s": 6.0, "unsettled": "refuse",
            "groups": [{"name": "targets", "assets": [f"{rel}/{a}" for a in TABLETOP_ASSETS], "count": [count, count]}]}


def tabletop_scene(out: Path, count: int, seed: int, frame: int) -> dict:
    """Write the scene file ``out`` with ``count`` dropped objects; returns the placement's report."""
    import os

    import tomli_w

    from render.io.atomic import write_text
    from render.placement.place import load_placement, place
    from render.scene.loader import load_scene

    rel = os.path.relpath(ROOT / "assets", out.parent)
    table = room(rel)
    out.parent.mkdir(parents=True, exist_ok=True)
    empty = out.with_name(f".{out.stem}_empty.toml")
    empty.write_text(tomli_w.dumps(table))
    try:
        base = load_scene(empty)
        plan = load_placement(placement_table(count, str(ROOT / "assets")), ROOT / "tools" / "make_tabletop_scene.py", base)
        arr = place(plan, seed, frame)
    finally:
        empty.unlink()
    for o in arr.objects:
        obj = o.scene_object()
        obj["file"] = os.path.relpath(obj["file"], out.parent)
        table["objects"].append(obj)
    header = (f"# Made by tools/make_tabletop_scene.py --count {count} --seed {seed} --frame {frame}: {len(arr.objects)} shipped assets\n"
              "# dropped onto the shipped table by render.placement (physics, PyBullet), in a room; see docs/placement.md.\n\n")
    write_text(out, header + tomli_w.dumps(table))
    return arr.report


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "scenes" / "tabletop.toml")
    args = ap.parse_args()
    print(tabletop_scene(args.out, args.count, args.seed, args.frame))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
