"""Core-pipeline benchmarks (issue 2), measured side by side in one run.

1. Whole process: ``render image`` (config -> files: EXR with ground truth,
   PNG, JSON) against a bare Python process that renders the same Mitsuba
   scene with the built-in ``perspective`` sensor and writes an EXR. Cornell
   box, 256x256, 128 spp, warm kernel cache for both, runs interleaved in
   pairs; the ratio is the median of the pairs' ratios (with a bootstrap
   interval), the ratio of the two medians alongside.
2. The camera sensor alone: our ``opencv_camera`` against ``perspective`` in
   one process on the same scene (render calls only), interleaved.
3. Time to first image of ``make render`` (configs/cornell_box.toml), with a
   cold and a warm kernel cache, and where it goes.

Both sides run from bytecode (the package is compiled first, as ``make``
does and as Python itself does on a first run unless PYTHONDONTWRITEBYTECODE
forbids it).

Usage: ``make bench`` or ``.venv/bin/python bench/core.py [--reps N]``.
Prints a markdown table; writes bench/results/core.json.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import re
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
RENDER = str(Path(PY).parent / "render")

W, H, SPP = 256, 256, 128
POSITION, TARGET = [0.0, 1.0, 3.9], [0.0, 1.0, 0.0]
FOV_DEG = 39.3


def bench_config(tmp: Path) -> Path:
    cfg = tmp / "bench_cornell.toml"
    cfg.write_text(f"""
name = "bench_cornell"
[scene]
file = "{ROOT / 'scenes/cornell_box.toml'}"
[camera]
model = "pinhole"
width = {W}
height = {H}
fov_deg = {FOV_DEG}
position = {POSITION}
look_at = {TARGET}
[render]
spp = {SPP}
max_depth = 8
""")
    return cfg


def bare_script(tmp: Path) -> Path:
    """A standalone script: only mitsuba, the scene as a literal dict."""
    from render.engine.setup import start

    mi = start("llvm_ad_rgb", 0)
    import numpy as np

    from render.engine.scene_builder import build_dict
    from render.scene.loader import load_scene

    def lit(x):
        if isinstance(x, dict):
            return "{" + ", ".join(f"{k!r}: {lit(v)}" for k, v in x.items()) + "}"
        if isinstance(x, mi.ScalarTransform4f):
            return f"T({np.array(x.matrix).tolist()!r})"
        if isinstance(x, (list, tuple)):
            return "[" + ", ".join(lit(v) for v in x) + "]"
        return repr(x)

    d = build_dict(load_scene(ROOT / "scenes/cornell_box.toml"))
    path = tmp / "bare_mitsuba.py"
    path.write_text(f"""import sys
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
T = lambda m: mi.ScalarTransform4f(m)
scene = {lit(d)}
scene["sensor"] = {{"type": "perspective", "fov": {FOV_DEG}, "fov_axis": "x",
    "to_world": mi.ScalarTransform4f().look_at(origin={POSITION}, target={TARGET}, up=[0, 1, 0]),
    "film": {{"type": "hdrfilm", "width": {W}, "height": {H}, "rfilter": {{"type": "box"}}}},
    "sampler": {{"type": "multijitter", "sample_count": {SPP}}}}}
scene["integrator"] = {{"type": "path", "max_depth": 8}}
img = mi.render(mi.load_dict(scene, optimize=False), spp={SPP}, seed=0)
mi.Bitmap(img).write(sys.argv[1])
""")
    return path


def timed(cmd, env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def whole_process(tmp: Path, reps: int) -> dict:
    cfg, bare = bench_config(tmp), bare_script(tmp)
    ours_cmd = [RENDER, "image", str(cfg), "--out", str(tmp / "ours"), "--quiet"]
    bare_cmd = [PY, str(bare), str(tmp / "bare.exr")]
    timed(ours_cmd), timed(bare_cmd)  # warm the kernel caches of both
    ours, base = [], []
    for _ in range(reps):
        ours.append(timed(ours_cmd))
        base.append(timed(bare_cmd))
    paired, ci = paired_ratio(ours, base)
    return {"ours_s": statistics.median(ours), "bare_s": statistics.median(base), "ratio": paired, "ratio_ci95": ci,
            "ratio_of_medians": statistics.median(ours) / statistics.median(base), "reps": reps,
            "ours_all_s": ours, "bare_all_s": base}


def paired_ratio(ours: list, base: list, n: int = 4000) -> tuple[float, list]:
    """Median of the per-pair ratios ours/bare, with its 95 % bootstrap interval (pairs resampled).

    The two runs of a pair follow each other, so they share the machine's
    state of the moment: a slow stretch of a shared host lengthens both, and
    the pair's ratio keeps what the process adds. The ratio of the two
    medians (also reported) mixes stretches and moves with them.
    """
    import numpy as np

    r = np.asarray(ours) / np.asarray(base)
    idx = np.random.default_rng(0).integers(0, r.size, (n, r.size))
    boot = np.median(r[idx], axis=1)
    return float(np.median(r)), [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]


SENSOR_ONLY = r"""
import json, statistics, sys, time
sys.path.insert(0, sys.argv[1])
from render.api import load_config
from render.frame import open_engine
import drjit as dr
L = load_config(sys.argv[2])
r = open_engine(L)
mi = r.mi
from render.engine.scene_builder import build_dict
d = build_dict(L.scene)
d["sensor"] = {"type": "perspective", "fov": %(fov)s, "fov_axis": "x",
  "to_world": mi.ScalarTransform4f().look_at(origin=%(pos)s, target=%(tgt)s, up=[0, 1, 0]),
  "film": {"type": "hdrfilm", "width": %(w)d, "height": %(h)d, "rfilter": {"type": "box"}},
  "sampler": {"type": "multijitter", "sample_count": %(spp)d}}
d["integrator"] = {"type": "path", "max_depth": 8}
builtin = mi.load_dict(d, optimize=False)
def run(scene, seed):
    t0 = time.perf_counter(); img = mi.render(scene, spp=%(spp)d, seed=seed); dr.eval(img); dr.sync_thread()
    return time.perf_counter() - t0
run(r.scene, 0); run(builtin, 0)
ours, base = [], []
for k in range(int(sys.argv[3])):
    ours.append(run(r.scene, k + 1)); base.append(run(builtin, k + 1))
print(json.dumps({"ours_s": statistics.median(ours), "perspective_s": statistics.median(base)}))
"""


def sensor_only(tmp: Path, reps: int) -> dict:
    script = tmp / "sensor_only.py"
    script.write_text(SENSOR_ONLY % {"fov": FOV_DEG, "pos": POSITION, "tgt": TARGET, "w": W, "h": H, "spp": SPP})
    out = subprocess.run([PY, str(script), str(ROOT), str(bench_config(tmp)), str(reps)], check=True,
                         capture_output=True, text=True).stdout
    # Mitsuba's C++ log lines share stdout: take the JSON line
    r = json.loads(re.findall(r"\{[^{}]*\}", out)[-1])
    r["ratio"] = r["ours_s"] / r["perspective_s"]
    return r


def first_image(tmp: Path) -> dict:
    """`render image configs/cornell_box.toml` with a cold and a warm kernel cache."""
    out = {}
    cache = tmp / "drjit_cache"
    for label in ("cold", "warm"):
        env = dict(os.environ, DRJIT_CACHE_DIR=str(cache))
        t0 = time.perf_counter()
        p = subprocess.run([RENDER, "image", str(ROOT / "configs/cornell_box.toml"), "--out", str(tmp / f"first_{label}")],
                           env=env, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        line = [l for l in p.stderr.splitlines() if l.startswith("render: wrote")][-1]
        parts = dict(kv.strip().rsplit(" ", 1) for kv in line.split("(", 1)[1].rstrip(")").split(","))
        stages = {k: float(v.rstrip("s")) for k, v in parts.items()}
        stages["start-up and imports"] = wall - stages["total"]
        out[label] = {"wall_s": wall, **stages}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    # both sides start from bytecode, as a user's second run does: Mitsuba's modules have theirs from pip;
    # ours may not, where PYTHONDONTWRITEBYTECODE stops Python writing it (then ~0.1 s of compiling per run)
    compileall.compile_dir(ROOT / "render", quiet=1)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        res = {"whole_process": whole_process(tmp, args.reps)}
        print(res, flush=True)
        res["sensor_only"] = sensor_only(tmp, args.reps + 2)
        print(res["sensor_only"], flush=True)
        res["first_image"] = first_image(tmp)
    (RESULTS / "core.json").write_text(json.dumps(res, indent=2))
    wp, so = res["whole_process"], res["sensor_only"]
    print("| benchmark | ours | baseline | ratio |\n|---|---|---|---|")
    lo, hi = wp["ratio_ci95"]
    print(f"| `render image` process vs bare Mitsuba process ({W}x{H}, {SPP} spp, Cornell box; median of {wp['reps']} pairs' ratios, "
          f"95 % interval; ratio of the medians) | {wp['ours_s']:.2f} s | {wp['bare_s']:.2f} s "
          f"| {wp['ratio']:.3f} ({lo:.3f}-{hi:.3f}; {wp['ratio_of_medians']:.3f}) |")
    print(f"| camera sensor alone vs `perspective` (render calls) | {so['ours_s']:.3f} s | {so['perspective_s']:.3f} s | {so['ratio']:.3f} |")
    for label, st in res["first_image"].items():
        print(f"\nmake render, {label} kernel cache: " + ", ".join(f"{k} {v:.2f} s" for k, v in st.items()))


if __name__ == "__main__":
    main()
