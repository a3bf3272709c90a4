"""A grid of a dataset's frames with their labels drawn over them, read back from the written files.

The visible masks come from ``coco_instances.json`` (compressed RLE decoded
by pycocotools) and the boxes from BOP's ``scene_gt_info.json``
(``bbox_visib``, ``x, y, w, h`` with BOP's ``w = x_max - x_min``), so the
picture shows what a user of the folder reads, not the renderer's memory.
Only the objects whose COCO category name matches ``--objects`` (a glob;
default ``targets/*``, the placed group) are drawn.

Usage
-----
    .venv/bin/python tools/dataset_overlay.py outputs/dataset_tabletop [--frames 8] [--columns 4]
        [--objects 'targets/*'] [--width 320] [--out docs/images/dataset_tabletop.png]
"""

from __future__ import annotations

import argparse
import colorsys
import fnmatch
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def colour(k: int) -> tuple[int, int, int]:
    """A distinct saturated colour for the k-th object (golden-ratio hues)."""
    r, g, b = colorsys.hsv_to_rgb((k * 0.618034) % 1.0, 0.85, 1.0)
    return int(255 * r), int(255 * g), int(255 * b)


def overlay(folder: Path, image: dict, annotations: list[dict], names: dict, boxes: dict, pattern: str):
    """One frame (PIL image) with the matching objects' masks tinted and their visible boxes drawn."""
    from PIL import Image, ImageDraw
    from pycocotools import mask as rle

    rgb = np.asarray(Image.open(folder / image["file_name"]).convert("RGB"), np.float64)
    outlines = []
    for a in annotations:
        name = names[a["category_id"]]
        if not fnmatch.fnmatchcase(name, pattern):
            continue
        m = rle.decode(a["segmentation"]).astype(bool)
        c = np.array(colour(a["category_id"]), np.float64)
        rgb[m] = 0.45 * rgb[m] + 0.55 * c
        outlines.append((boxes.get(a["category_id"]), tuple(int(v) for v in c)))
    out = Image.fromarray(np.clip(rgb, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(out)
    for box, c in outlines:
        if box is not None and box[2] >= 0:
            x, y, w, h = box
            draw.rectangle([x, y, x + w, y + h], outline=c, width=1)
    return out


def main() -> int:
    from PIL import Image

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--columns", type=int, default=4)
    ap.add_argument("--objects", default="targets/*")
    ap.add_argument("--width", type=int, default=320, help="width of each tile (px)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "dataset_tabletop.png")
    args = ap.parse_args()
    coco = json.loads((args.folder / "coco_instances.json").read_text())
    info = json.loads((args.folder / "scene_gt_info.json").read_text())
    gt = json.loads((args.folder / "scene_gt.json").read_text())
    names = {c["id"]: c["name"] for c in coco["categories"]}
    tiles = []
    for image in sorted(coco["images"], key=lambda i: i["id"])[:args.frames]:
        key = str(image["id"])
        # scene_gt lists every object in instance-id order (gt_id = id - 1); COCO's category id is the instance id
        boxes = {gt_id + 1: entry["bbox_visib"] for gt_id, entry in enumerate(info[key]) if gt_id < len(gt[key])}
        anns = [a for a in coco["annotations"] if a["image_id"] == image["id"]]
        tile = overlay(args.folder, image, anns, names, boxes, args.objects)
        scale = args.width / tile.width
        tiles.append(tile.resize((args.width, round(tile.height * scale)), Image.LANCZOS) if scale != 1 else tile)
    if not tiles:
        print(f"{args.folder}: no frames in coco_instances.json", file=sys.stderr)
        return 2
    cols = min(args.columns, len(tiles))
    rows = -(-len(tiles) // cols)
    w, h = tiles[0].size
    grid = Image.new("RGB", (cols * w, rows * h), (255, 255, 255))
    for k, tile in enumerate(tiles):
        grid.paste(tile, ((k % cols) * w, (k // cols) * h))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    grid.save(args.out, optimize=True)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
