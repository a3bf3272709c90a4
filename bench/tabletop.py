"""The tabletop's per-frame cost: a new physics arrangement of 20 assets each frame against the same frame with the poses fixed.

The scene is scenes/tabletop.toml's room and table (tools/make_tabletop_scene.py)
with 20 shipped assets: the shipped dataset's placement
(configs/dataset_tabletop.toml: its CoACD settings and five files, in a
start region larger than its, which holds 15),
each file a group of four copies, so every frame holds the same files and a
new arrangement only moves instances. One process, one loaded scene, 640 x 480,
64 spp, max_depth 6, the camera fixed above the table; each frame renders
the radiance and the ground truth (ids, depth, normals) as a dataset frame
does.

* **fixed**: the same frame rendered again right after, its poses already
  set: the frame a dataset with fixed poses renders.
* **randomised**: per frame, ``render.placement.place`` drops the 20 assets
  with PyBullet (the CoACD cache warm: the decomposition is a one-off per
  asset), the poses go to the loaded scene through ``Engine.set_objects``
  (each asset's ``instance.to_world`` through ``mi.traverse``), then the same
  render.

Each frame is rendered randomised, then fixed, so both see the same machine load and the same content;
medians of ``--frames`` frames each after one warm-up frame. Reported: the
ratio (target <= 1.3, physics included), physics alone (target < 1 s), the
rearrangement (``set_objects``, target <= 25 ms), and the kernels compiled
after the first randomised frame (Dr.Jit's kernel history, as
tests/dataset/test_kernels.py counts them: a launch not found in the
in-memory kernel cache). Then ``--memory-frames`` frames of a tiny render
(32 x 24, 1 spp) of the same scene re-arranged each frame, cycling through
ten physics arrangements, with the resident set size read from
``/proc/self/statm``: the least-squares slope over the frames after the
first 50 (target <= 1 MB per 100 frames).

Usage
-----
    .venv/bin/python bench/tabletop.py [--frames 5] [--memory-frames 500]

Prints a table and writes bench/results/tabletop.json.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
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

#: the shipped tabletop dataset's placement (its region, decomposition and five files), four copies of each file
CONFIG = ROOT / "configs" / "dataset_tabletop.toml"
COPIES = 4
#: the start region, larger than the config's (which holds 15 objects): 0.8 x 0.47 x 0.56 m over the table top (0.625 m)
REGION = {"min": [-0.4, 0.655, -0.28], "max": [0.4, 1.125, 0.28]}


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def placement_table() -> dict:
    """configs/dataset_tabletop.toml's ``[placement]``, each of its files a group of COPIES (20 objects, the same files every frame)."""
    import tomllib

    table = tomllib.loads(CONFIG.read_text())["placement"]
    files = [str((CONFIG.parent / f).resolve()) for f in table["groups"][0]["assets"]]
    groups = [{"name": Path(f).stem, "assets": [f], "count": [COPIES, COPIES]} for f in files]
    return {**{k: v for k, v in table.items() if k not in ("groups", "region")}, "region": REGION, "groups": groups}


def scene_and_plan(work: Path):
    """The scene file with the first arrangement in it, and the placement plan (its CoACD parts from the cache)."""
    import tomli_w

    from render.placement.place import load_placement, place
    from render.scene.loader import load_scene
    from tools.make_tabletop_scene import room

    table = room(str(ROOT / "assets"))
    (work / "empty.toml").write_text(tomli_w.dumps(table))
    plan = load_placement(placement_table(), work / "bench.toml", load_scene(work / "empty.toml"))
    arr = place(plan, 0, 0)
    table["objects"] += [o.scene_object() for o in arr.objects]
    (work / "scene.toml").write_text(tomli_w.dumps(table))
    return work / "scene.toml", plan, [o.name for o in arr.objects]


def loaded_config(work: Path, scene: Path, width: int, height: int, spp: int):
    from render.dataset.plan import plan_dataset

    config = work / f"bench_{width}.toml"
    config.write_text(f"""
name = "bench_tabletop"
[scene]
file = "{scene}"
[camera]
width = {width}
height = {height}
fx = {0.9375 * width}
position = [0.0, 1.55, 1.0]
look_at = [0.0, 0.625, 0.0]
up = [0.0, 1.0, 0.0]
[render]
spp = {spp}
max_depth = 6
[dataset]
frames = 1
""")
    return plan_dataset(config).frame(0)[1]


def moves(loaded, arr, names) -> dict:
    """``Engine.set_objects``' argument for an arrangement: every placed object at its new pose.

    An object that fell off the table is put back at its load-time pose, so
    that every frame sets the same 20 transforms (the same update kernel).
    """
    index = {o.name: i for i, o in enumerate(loaded.scene.objects)}
    out = {index[n] + 1: (loaded.scene.objects[index[n]], loaded.scene.material_of(loaded.scene.objects[index[n]])) for n in names}
    for p in arr.objects:
        i = index[p.name]
        so = p.scene_object()
        moved = loaded.scene.objects[i].model_copy(update={"position": so["position"], "rotation_deg": so["rotation_deg"]})
        out[i + 1] = (moved, loaded.scene.material_of(moved))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--memory-frames", type=int, default=500)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--spp", type=int, default=64)
    args = ap.parse_args()

    import drjit as dr

    from render.placement.place import place
    from render.seeds import FrameSeeds
    from tests.helpers import engine

    work = Path(tempfile.mkdtemp(prefix="bench-tabletop-"))
    atexit.register(shutil.rmtree, work, True)  # the scene and configs written for the bench
    t = time.perf_counter()
    scene, plan, names = scene_and_plan(work)
    print(f"scene and placement plan: {time.perf_counter() - t:.1f} s ({len(names)} objects)")
    loaded = loaded_config(work, scene, args.width, args.height, args.spp)
    eng = engine(loaded)
    counts = eng.pass_counts(args.spp)

    def render(frame: int) -> float:
        t = time.perf_counter()
        eng.radiance(counts, FrameSeeds(0, frame).mitsuba(len(counts)))
        eng.ground_truth()
        return time.perf_counter() - t

    eng.set_objects(moves(loaded, place(plan, 0, 0), names))
    render(0)  # warm-up: the kernels compiled
    fixed, randomised, physics, rearrange, render_s, fresh, settled = [], [], [], [], [], [], 0
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for frame in range(1, args.frames + 2):
            dr.kernel_history()  # reading the history clears it
            t = time.perf_counter()
            arr = place(plan, 0, frame)
            t_phys = time.perf_counter()
            eng.set_objects(moves(loaded, arr, names))
            t_set = time.perf_counter()
            r = render(frame)
            randomised.append(time.perf_counter() - t)
            physics.append(t_phys - t)
            rearrange.append(t_set - t_phys)
            render_s.append(r)
            fixed.append(render(frame))  # the same frame again, its poses now fixed: no physics, no set_objects
            settled += bool(arr.report["settled"])
            kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            fresh.append(sum(1 for k in kernels if not k["cache_hit"] or k["cache_disk"]))
            print(f"frame {frame}: fixed {fixed[-1]:.2f} s, randomised {randomised[-1]:.2f} s (physics {physics[-1]:.3f} s, "
                  f"set_objects {1e3 * rearrange[-1]:.1f} ms, render {r:.2f} s), {len(kernels)} kernels launched, {fresh[-1]} compiled")
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    steady = slice(1, None)  # the first randomised frame may compile the set-up of new transforms; the rest must not
    med = {k: statistics.median(v[steady]) for k, v in
           {"fixed_s": fixed, "randomised_s": randomised, "physics_s": physics, "rearrange_s": rearrange, "render_s": render_s}.items()}

    # memory: a tiny frame re-arranged each frame, poses cycling through ten physics arrangements
    small = loaded_config(work, scene, 32, 24, 1)
    tiny = engine(small)
    tiny_counts = tiny.pass_counts(1)
    arrangements = [moves(small, place(plan, 0, k), names) for k in range(10)]
    rss = []
    t = time.perf_counter()
    for frame in range(args.memory_frames):
        tiny.set_objects(arrangements[frame % len(arrangements)])
        tiny.radiance(tiny_counts, FrameSeeds(0, frame).mitsuba(len(tiny_counts)))
        tiny.ground_truth()
        rss.append(rss_mb())
    memory_s = time.perf_counter() - t
    x = np.arange(len(rss))[50:]
    slope = float(np.polyfit(x, np.asarray(rss)[50:], 1)[0]) * 100 if len(x) > 2 else float("nan")

    result = {"objects": len(names), "width": args.width, "height": args.height, "spp": args.spp, "frames": args.frames,
              "ratio": med["randomised_s"] / med["fixed_s"], **med, "settled_frames": settled,
              "compiled_after_first": fresh[1:], "compiled_first": fresh[0],
              "memory_frames": args.memory_frames, "rss_start_mb": rss[0], "rss_end_mb": rss[-1], "rss_mb_per_100_frames": slope,
              "memory_frames_s": memory_s, "load_average": os.getloadavg()[0]}
    print(f"\n| 20 assets, {args.width} x {args.height}, {args.spp} spp | median of {args.frames} |")
    print("|---|---|")
    print(f"| fixed poses (render + ground truth) | {med['fixed_s']:.2f} s |")
    print(f"| randomised (physics + set_objects + the same render) | {med['randomised_s']:.2f} s |")
    print(f"| ratio (target <= 1.3) | x{result['ratio']:.2f} |")
    print(f"| physics alone (target < 1 s) | {med['physics_s']:.3f} s ({settled} of {args.frames + 1} frames at rest) |")
    print(f"| rearrangement, set_objects (target <= 25 ms) | {1e3 * med['rearrange_s']:.1f} ms |")
    print(f"| kernels compiled per frame after the first randomised frame | {fresh[1:]} (first: {fresh[0]}) |")
    print(f"| RSS over {args.memory_frames} tiny frames | {rss[0]:.1f} -> {rss[-1]:.1f} MB, slope {slope:.3f} MB per 100 frames (target <= 1) |")
    print(f"| load average | {result['load_average']:.1f} |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "tabletop.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
