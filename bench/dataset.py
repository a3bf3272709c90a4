"""Dataset benchmarks (issue 4), measured side by side in one run.

1. Steady-state cost of one dataset frame against a bare Python loop. The
   Cornell box, 256x256, 64 spp, max_depth 8, pinhole, orbiting poses. Ours:
   one frame of ``render dataset`` as a worker renders it (the frame's
   config validated, camera set through ``dr.opaque`` values, beauty and
   ground-truth passes, sensor stage and ISP, EXR + PNG + raw TIFF + DNG +
   JSON + 16-bit depth PNG written atomically and hashed, the manifest line
   appended). Baseline: the same scene loaded in the same process with
   Mitsuba's built-in ``perspective`` sensor, each pose set through
   ``mi.traverse`` and an EXR written per frame (``Bitmap.write``,
   synchronous). Both warm (frame 0 of each is not counted), frames
   interleaved, the median of ``--frames`` frames each (the machine is
   shared). Criterion: ours / bare <= 1.20.
2. Frames per minute of ``render dataset`` with 1 and 2 local workers on the
   same dataset (separate processes, the kernel cache warm): over the whole
   run, and in the steady state (after each run's first frame).

Usage: ``make bench`` or ``.venv/bin/python bench/dataset.py [--frames N] [--workers-frames N]``.
Prints a markdown table; writes bench/results/dataset.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"
PY = sys.executable

W = H = 256
SPP = 64
FOV_DEG = 39.3
TARGET = [0.0, 1.0, 0.0]


def bench_config(tmp: Path, frames: int) -> Path:
    cfg = tmp / "bench_dataset.toml"
    cfg.write_text(f"""
name = "bench_dataset"
seed = 0
[scene]
file = "{ROOT / 'scenes/cornell_box.toml'}"
[camera]
model = "pinhole"
width = {W}
height = {H}
fov_deg = {FOV_DEG}
up = [0.0, 1.0, 0.0]
[render]
spp = {SPP}
max_depth = 8
[sensor]
exposure_s = 0.02
[outputs]
exr = true
png = true
raw = true
dng = true
metadata = true
[dataset]
frames = {frames}
[dataset.vary]
"camera.position" = {{ orbit = {{ target = {TARGET}, radius = [3.6, 4.2], azimuth_deg = [-30.0, 30.0], elevation_deg = [0.0, 20.0] }} }}
""")
    return cfg


class Bare:
    """The baseline: the scene with Mitsuba's perspective sensor, a pose per frame, an EXR per frame."""

    def __init__(self, plan, out: Path):
        from render.engine.scene_builder import build_dict
        from render.engine.setup import start
        from render.scene.loader import load_scene

        self.mi = mi = start("llvm_ad_rgb", 0)
        d = build_dict(load_scene(ROOT / "scenes/cornell_box.toml"))
        d["sensor"] = {"type": "perspective", "fov": FOV_DEG, "fov_axis": "x",
                       "to_world": mi.ScalarTransform4f().look_at(origin=[0, 1, 4], target=TARGET, up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}},
                       "sampler": {"type": "multijitter", "sample_count": SPP}}
        d["integrator"] = {"type": "path", "max_depth": 8}
        self.scene = mi.load_dict(d, optimize=False)
        self.params = mi.traverse(self.scene)
        self.key = next(k for k in self.params.keys() if k.endswith("to_world") and "sensor" in k)
        self.plan, self.out = plan, out
        out.mkdir(parents=True, exist_ok=True)

    def frame(self, index: int) -> float:
        mi = self.mi
        t0 = time.perf_counter()
        position = self.plan.values(index)["camera.position"]
        self.params[self.key] = mi.ScalarTransform4f().look_at(origin=position, target=TARGET, up=[0, 1, 0])
        self.params.update()
        img = mi.render(self.scene, spp=SPP, seed=index)
        mi.Bitmap(img).write(str(self.out / f"{index:06d}.exr"))
        return time.perf_counter() - t0


def steady_state(tmp: Path, frames: int) -> dict:
    from render.dataset.folder import DatasetFolder
    from render.dataset.plan import plan_dataset
    from render.dataset.worker import frame_job

    plan = plan_dataset(bench_config(tmp, frames + 1))
    out = tmp / "ours"
    folder = DatasetFolder(out)
    folder.prepare(plan, overwrite=True)
    bare = Bare(plan, tmp / "bare")

    def ours(index):
        t0 = time.perf_counter()
        record = frame_job(plan, index, out)
        folder.append(record)
        return time.perf_counter() - t0

    ours(0), bare.frame(0)  # load, compile (or fetch) the kernels
    t_ours, t_bare = [], []
    for i in range(1, frames + 1):
        t_ours.append(ours(i))
        t_bare.append(bare.frame(i))
    files = sorted(p.name for p in (out / "frames").iterdir() if p.name.startswith("000001")) + ["depth/000001.png"]
    m_ours, m_bare = statistics.median(t_ours), statistics.median(t_bare)
    return {"ours_s": m_ours, "bare_s": m_bare, "ratio": m_ours / m_bare, "frames": frames,
            "ours_all_s": t_ours, "bare_all_s": t_bare, "files_per_frame": files}


def workers_run(tmp: Path, frames: int, workers: int) -> dict:
    """Wall time of ``render dataset --workers N`` and when its first frame was finished."""
    cfg = bench_config(tmp, frames)
    out = tmp / f"workers{workers}"
    manifest = out / "manifest.jsonl"
    t0 = time.perf_counter()
    proc = subprocess.Popen([PY, "-m", "render.cli", "dataset", str(cfg), "--out", str(out), "--workers", str(workers),
                             "--quiet", "--overwrite"], cwd=ROOT)
    first = None
    while proc.poll() is None:
        if first is None and manifest.is_file() and manifest.stat().st_size > 0:
            first = time.perf_counter() - t0
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"render dataset --workers {workers} failed ({proc.returncode})")
    return {"workers": workers, "frames": frames, "wall_s": wall, "first_frame_s": first,
            "frames_per_min": 60.0 * frames / wall, "steady_frames_per_min": 60.0 * (frames - 1) / (wall - first)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=8, help="steady-state frames timed for each of ours and the baseline")
    ap.add_argument("--workers-frames", type=int, default=16, help="frames of the dataset rendered with 1 and 2 workers")
    args = ap.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        res = {"steady_state": steady_state(tmp, args.frames),
               "workers": [workers_run(tmp, args.workers_frames, n) for n in (1, 2)],
               "cores": os.cpu_count(), "load_average": os.getloadavg()}
    (RESULTS / "dataset.json").write_text(json.dumps(res, indent=2))
    st = res["steady_state"]
    print("| benchmark | ours | baseline | ratio |\n|---|---|---|---|")
    print(f"| dataset frame, steady state, vs bare Mitsuba loop ({W}x{H}, {SPP} spp, Cornell box, orbit) "
          f"| {st['ours_s']:.2f} s | {st['bare_s']:.2f} s | {st['ratio']:.3f} |")
    print(f"\nfiles per frame: {', '.join(st['files_per_frame'])}")
    print("\n| workers | frames | wall | first frame | frames/min (whole run) | frames/min (steady) |\n|---|---|---|---|---|---|")
    for r in res["workers"]:
        print(f"| {r['workers']} | {r['frames']} | {r['wall_s']:.1f} s | {r['first_frame_s']:.1f} s | "
              f"{r['frames_per_min']:.1f} | {r['steady_frames_per_min']:.1f} |")
    print(f"\n{res['cores']} cores, load average {', '.join(f'{x:.1f}' for x in res['load_average'])} (shared machine)")


if __name__ == "__main__":
    main()
