"""What varying the placed objects' materials costs: the shipped tabletop pool with and without ``placement.groups.<name>.material.<field>``.

Three engines load the pool of configs/dataset_tabletop.toml (five files x 15
copies = 75 slots) in one process, side by side, the camera fixed above the
table:

* **shared**: the config without its material keys: one shapegroup per file,
  the files' own materials (the baseline).
* **colour**: the config's keys (base colour by ``hsv``, roughness and
  metallic by ``uniform``): every slot's parts world-space meshes with BSDFs of their own.
* **image**: ``base_color.file`` drawn from two 256 x 256 PNGs (written by
  the bench) and the roughness: a bitmap per slot, its pixels swapped.

Each frame the same physics arrangement (``render.dataset.placed.arrange``,
once for the three) is shown on every engine (each engine's
``set_objects`` timed: re-posing instances, or the world-space meshes of
the slots with materials of their own), then the materials are drawn and
set (``render.dataset.placed_materials.apply``, timed), then each engine
renders the radiance and the ground truth. Reported: each engine's load
time and the resident set size it added (``/proc/self/statm``; a warm-up
engine is loaded and dropped first, so the first does not pay Mitsuba's
start), the medians of those timings (ms), the render time of each against
the shared one (ratio, same frame, same samples), and the kernels compiled
after the first frame (Dr.Jit's kernel history, as
tests/dataset/test_kernels.py counts them).

Usage
-----
    .venv/bin/python bench/placed_materials.py [--frames 4] [--width 320 --height 240 --spp 32]

Prints a table and writes bench/results/placed_materials.json.
"""

from __future__ import annotations

import argparse
import atexit
import gc
import json
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"
CONFIG = ROOT / "configs" / "dataset_tabletop.toml"
KEYS = re.compile(r'^"placement\.groups\..*$\n', re.M)
IMAGE_KEYS = ('"placement.groups.targets.material.base_color.file" = { files = "tex/*.png" }\n'
              '"placement.groups.targets.material.roughness" = { uniform = [0.15, 0.8] }\n')


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def configs(work: Path, width: int, height: int, spp: int) -> dict:
    """The shipped config at the bench's size, its camera fixed: without its material keys, with them, with an image key instead."""
    from PIL import Image

    text = CONFIG.read_text().replace('file = "../scenes/', f'file = "{ROOT}/scenes/').replace('"../assets/', f'"{ROOT}/assets/')
    text = re.sub(r"^width = \d+$", f"width = {width}", text, flags=re.M)
    text = re.sub(r"^height = \d+$", f"height = {height}", text, flags=re.M)
    text = re.sub(r"^fx = .*$", f"fx = {0.9375 * width}", text, flags=re.M)
    text = re.sub(r"^spp = \d+$", f"spp = {spp}", text, flags=re.M)
    text = re.sub(r'^"camera\.look_at" = .*$\n', "", text, flags=re.M)  # the [camera]'s pose: the same view for all
    (work / "tex").mkdir()
    rng = np.random.default_rng(0)
    for i in range(2):
        Image.fromarray(rng.integers(0, 256, (256, 256, 3), dtype=np.uint8)).save(work / "tex" / f"t{i}.png")
    shared = KEYS.sub("", text)
    out = {}
    for name, body in (("shared", shared), ("colour", text), ("image", shared + IMAGE_KEYS)):
        (work / f"{name}.toml").write_text(body)
        out[name] = work / f"{name}.toml"
    return out


def timed(method, into: list):
    """``method`` wrapped: each call's duration (ms) appended to ``into``."""
    def call(*args):
        t = time.perf_counter()
        method(*args)
        into.append(1e3 * (time.perf_counter() - t))
    return call


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=32)
    args = ap.parse_args()

    import drjit as dr

    from render.dataset.placed import arrange
    from render.dataset.placed_materials import apply
    from render.dataset.plan import plan_dataset
    from render.frame import open_engine
    from render.seeds import FrameSeeds

    work = Path(tempfile.mkdtemp(prefix="bench-placed-materials-"))
    atexit.register(shutil.rmtree, work, True)
    plans = {name: plan_dataset(path) for name, path in configs(work, args.width, args.height, args.spp).items()}

    def load(plan):
        _, loaded = plan.frame(0)
        own = plan.placed_materials.load if plan.placed_materials is not None else None
        return open_engine(loaded.with_scene(plan.placement.load_scene(loaded.scene)), plan.kernels[0], own)

    del_me = load(plans["shared"])  # warm-up: Mitsuba's start and the files' first read, paid by none of the three
    del del_me
    gc.collect()
    engines, load_s, load_mb, pose_ms = {}, {}, {}, {}
    for name, plan in plans.items():
        before, t = rss_mb(), time.perf_counter()
        engines[name] = load(plan)
        load_s[name], load_mb[name] = time.perf_counter() - t, rss_mb() - before
        pose_ms[name] = []
        engines[name].set_objects = timed(engines[name].set_objects, pose_ms[name])
    base = plans["shared"]
    counts = engines["shared"].pass_counts(args.spp)
    set_ms = {"colour": [], "image": []}
    render_s = {name: [] for name in engines}
    fresh = []
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for frame in range(args.frames + 1):
            dr.kernel_history()  # reading the history clears it
            _, loaded = base.frame(frame)
            arranged = arrange(base.placement, loaded, base.seed, frame, list(engines.values()))
            for name in set_ms:
                t = time.perf_counter()
                apply(plans[name].placed_materials, plans[name].seed, frame, arranged.shown, [engines[name]])
                set_ms[name].append(1e3 * (time.perf_counter() - t))
            for name, eng in engines.items():
                t = time.perf_counter()
                eng.radiance(counts, FrameSeeds(base.seed, frame).mitsuba(len(counts)))
                eng.ground_truth()
                render_s[name].append(time.perf_counter() - t)
            kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            fresh.append(sum(1 for k in kernels if not k["cache_hit"] or k["cache_disk"]))
            print(f"frame {frame}: {len(arranged.shown)} objects; set materials colour {set_ms['colour'][-1]:.1f} ms, "
                  f"image {set_ms['image'][-1]:.1f} ms; render " + ", ".join(f"{n} {v[-1]:.2f} s" for n, v in render_s.items())
                  + f"; {len(kernels)} kernels launched, {fresh[-1]} compiled")
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    steady = slice(1, None)  # frame 0 compiles; the rest must not
    med_set = {n: statistics.median(v[steady]) for n, v in set_ms.items()}
    med_pose = {n: statistics.median(v[steady]) for n, v in pose_ms.items()}
    ratio = {n: statistics.median([a / b for a, b in zip(render_s[n][steady], render_s["shared"][steady])]) for n in ("colour", "image")}
    result = {"slots": len(base.placement.slots), "width": args.width, "height": args.height, "spp": args.spp, "frames": args.frames,
              "load_s": load_s, "load_rss_mb": load_mb, "set_objects_ms": med_pose, "set_materials_ms": med_set, "render_ratio": ratio,
              "render_s": {n: statistics.median(v[steady]) for n, v in render_s.items()},
              "compiled_first": fresh[0], "compiled_after_first": fresh[1:], "load_average": os.getloadavg()[0]}
    print(f"\n| {len(base.placement.slots)} slots, {args.width} x {args.height}, {args.spp} spp | shared (files' materials) | colour | image |")
    print("|---|---|---|---|")
    print("| load | " + " | ".join(f"{load_s[n]:.2f} s, +{load_mb[n]:.0f} MB RSS" for n in engines) + " |")
    print("| showing the arrangement, set_objects (median) | " + " | ".join(f"{med_pose[n]:.1f} ms" for n in engines) + " |")
    print(f"| setting the frame's materials (median) | | {med_set['colour']:.1f} ms | {med_set['image']:.1f} ms |")
    print("| render + ground truth (median) | " + " | ".join(f"{result['render_s'][n]:.2f} s" for n in engines) + " |")
    print(f"| render against shared | | x{ratio['colour']:.2f} | x{ratio['image']:.2f} |")
    print(f"| kernels compiled per frame after the first | {fresh[1:]} (first: {fresh[0]}) | | |")
    print(f"| load average | {result['load_average']:.1f} | | |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "placed_materials.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
