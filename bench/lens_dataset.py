"""A dataset that varies a real lens's f-number and focus per frame against the same dataset with them fixed (issue 26, item 3).

The Cornell box through the 50 mm double Gauss (configs/lenses/double_gauss_50mm.toml,
RGB variant), two datasets that differ only in their ``[dataset.vary]``:
*varying* draws ``camera.lens.f_number`` log-uniform in [2, 11] and
``camera.lens.focus_distance_m`` uniform in [2.5, 4.5] m per frame; *fixed*
renders every frame at f/2.8 focused at 3.2 m. One frame is what a
worker renders (:func:`render.dataset.worker.frame_job`: the frame's config
validated, the camera set, beauty and ground truth, files written and
hashed) plus its manifest line. The lens set-ups of the plan are dropped
before rendering (``LensSystem``'s cache cleared), as in a worker process
that did not plan the dataset: every varying frame builds its own lens,
the fixed dataset builds one. Frame 0 of each (the kernel compile, the
scene load) is not counted; then the frames alternate, and the medians are
compared. Target: varying / fixed <= 1.1. The plan's validation of every
frame (which also sets every frame's lens up, to check it) is timed
per frame too. A third dataset, *varying, numpy*, is the varying one with
the exit-pupil search's rays traced by numpy as before
:mod:`render.engine.pupil_search` (the same boxes, bit for bit), on the
same lens settings (each varying frame drops the set-ups kept, all but the
fixed lens's, so that neither finds the other's): the gain, measured in
the same run, frame for frame.

Usage
-----
    .venv/bin/python bench/lens_dataset.py [--frames 12] [--size 160x120] [--spp 4]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"

VARY = """[dataset.vary]
"camera.lens.f_number" = { log_uniform = [2.0, 11.0] }
"camera.lens.focus_distance_m" = { uniform = [2.5, 4.5] }
"""


def config(tmp: Path, name: str, frames: int, width: int, height: int, spp: int, vary: bool, seed: int = 0) -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(f"""
name = "{name}"
seed = {seed}
[scene]
file = "{ROOT / 'scenes/cornell_box.toml'}"
[camera]
model = "lens"
width = {width}
height = {height}
sensor_width_mm = 24.0
position = [0.0, 0.95, 3.2]
look_at = [0.1, 0.68, 0.0]
[camera.lens]
prescription = "{ROOT / 'lenses/double_gauss_50mm.zmx'}"
f_number = 2.8
focus_distance_m = 3.2
[render]
spp = {spp}
max_depth = 8
variant = "llvm_ad_rgb"
[dataset]
frames = {frames}
{VARY if vary else ""}""")
    return path


@contextlib.contextmanager
def numpy_search():
    """The worker's exit-pupil search with numpy's ray test and band, as before render.engine.pupil_search."""
    from render.camera.lens import system as lens_system
    from render.engine import pupil_search

    kept = pupil_search.passes, pupil_search.BAND
    pupil_search.passes, pupil_search.BAND = lens_system.sensor_rays_pass, lens_system.PUPIL_BAND
    try:
        yield
    finally:
        pupil_search.passes, pupil_search.BAND = kept


def main() -> int:
    from render.camera.lens import system as lens_system
    from render.dataset.folder import DatasetFolder
    from render.dataset.plan import plan_dataset
    from render.dataset.worker import frame_job

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=12, help="frames timed of each dataset (after frame 0)")
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--spp", type=int, default=4)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        runs, plan_s = {}, {}
        plan_dataset(config(tmp, "warm", 2, w, h, args.spp, True))  # imports, glass catalogues: once per process, not per frame
        for name, vary in (("varying", True), ("varying, numpy", True), ("fixed", False)):
            t0 = time.perf_counter()
            plan = plan_dataset(config(tmp, name.replace(", ", "_"), args.frames + 1, w, h, args.spp, vary))
            plan_s[name] = (time.perf_counter() - t0) / plan.count
            folder = DatasetFolder(tmp / name.replace(", ", "_"))
            folder.prepare(plan, overwrite=True)
            runs[name] = (plan, folder)
        lens_system._CACHE.clear()  # as a worker process that did not plan: each frame sets its lens up itself

        def frame(name, index):
            plan, folder = runs[name]
            if name != "fixed":  # the two varying datasets draw the same settings: neither may find the other's set-up kept
                kept = {k: v for k, v in lens_system._CACHE.items() if (v.f_number, v.focus_distance_m) == (2.8, 3.2)}
                lens_system._CACHE.clear()
                lens_system._CACHE.update(kept)
            with numpy_search() if name.endswith("numpy") else contextlib.nullcontext():
                t0 = time.perf_counter()
                folder.append(frame_job(plan, index, tmp / name.replace(", ", "_")))
                return time.perf_counter() - t0

        for name in runs:  # load the scene, compile the kernels
            frame(name, 0)
        times = {name: [] for name in runs}
        for i in range(1, args.frames + 1):
            for name in runs:
                times[name].append(frame(name, i))
    med = {name: statistics.median(t) for name, t in times.items()}
    res = {"size": [w, h], "spp": args.spp, "frames": args.frames, "median_s": med, "ratio": med["varying"] / med["fixed"],
           "ratio_numpy_search": med["varying, numpy"] / med["fixed"],
           "plan_s_per_frame": plan_s, "all_s": times, "load_average": os.getloadavg()}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"lens_dataset_{w}x{h}.json").write_text(json.dumps(res, indent=2))
    print(f"{w} x {h}, {args.spp} spp, Cornell box through the 50 mm double Gauss, median of {args.frames} frames each, interleaved\n")
    print("| dataset | seconds per frame | plan: seconds per frame |\n|---|---|---|")
    for name in runs:
        print(f"| {name} | {med[name]:.3f} | {plan_s[name]:.3f} |")
    print(f"\nratio varying / fixed: {res['ratio']:.3f} (target 1.1); with numpy's search: {res['ratio_numpy_search']:.3f}")
    print(f"load average {', '.join(f'{x:.1f}' for x in res['load_average'])} (2 cores, shared)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
