"""The ghost pass's cost: ghosts off against no ghost key (the same kernel), and ghosts on against off.

The Cornell box with a point light added (inside the box, in view), 640 x 480, 64 spp,
through the uncoated 50 mm double Gauss (``bench/lens.double_gauss_raw``, RGB
variant), rendered side by side in one process (interleaved, best of
``--reps``): without ``ghosts``, with ``ghosts = false``, and with ``ghosts =
true`` (the path-traced radiance plus the ghost pass, 262144 rays per
light and path unless ``--rays``). The compiled kernels of the two "off"
runs are compared by their hashes (``drjit.kernel_history``): they must be
the same kernels. The first ghost pass's time (its kernels compiled: one
per surface pair) is reported apart.

Usage
-----
    .venv/bin/python bench/lens_ghosts.py [--reps 3] [--size 640x480] [--spp 64] [--rays 262144]
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.lens import double_gauss_raw  # noqa: E402

#: the point light added to the Cornell box: below the ceiling lamp, in view of the camera
LIGHT = '\n[[lights]]\ntype = "point"\nposition = [0.35, 1.45, 0.25]\nintensity = [4.0, 4.0, 4.0]\n'


def kernel_hashes(run) -> list:
    import drjit as dr

    dr.kernel_history_clear()
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
        run()
        history = dr.kernel_history()
    return sorted(str(k.get("hash")) for k in history if k.get("type") == dr.KernelType.JIT)


def main() -> int:
    from render.api import load_config
    from render.frame import open_engine
    from render.seeds import FrameSeeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--rays", type=int, default=1 << 18)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    folder = Path(tempfile.mkdtemp())
    raw = double_gauss_raw(w, h, args.spp)
    scene = folder / "cornell_point.toml"
    scene.write_text(Path(raw["scene"]["file"]).read_text() + LIGHT)
    raw["scene"]["file"] = str(scene)
    configs = {}
    for name, ghosts in (("no key", None), ("ghosts = false", False), ("ghosts = true", True)):
        r = copy.deepcopy(raw)
        if ghosts is not None:
            r["camera"]["lens"]["ghosts"] = ghosts
        if ghosts:
            r["camera"]["lens"]["ghost_rays"] = args.rays
        configs[name] = load_config(r)
    engines = {name: open_engine(loaded) for name, loaded in configs.items()}
    seeds = FrameSeeds(0)
    mitsuba = seeds.mitsuba(1)

    def radiance(name):
        e = engines[name]
        return e.radiance(e.pass_counts(args.spp), mitsuba)

    def frame(name):
        img = radiance(name)
        if configs[name].camera.ghost_rays:
            img = img + engines[name].ghosts(seeds.ghost_rng())
        return img

    hashes = {name: kernel_hashes(lambda n=name: radiance(n)) for name in ("no key", "ghosts = false")}  # compiles
    t0 = time.perf_counter()
    engines["ghosts = true"].ghosts(seeds.ghost_rng())
    first_pass = time.perf_counter() - t0
    best = {k: float("inf") for k in engines}
    ghost_pass = float("inf")
    for _ in range(args.reps):
        for name in engines:
            t0 = time.perf_counter()
            frame(name)
            best[name] = min(best[name], time.perf_counter() - t0)
        t0 = time.perf_counter()
        engines["ghosts = true"].ghosts(seeds.ghost_rng())
        ghost_pass = min(ghost_pass, time.perf_counter() - t0)
    same = hashes["no key"] == hashes["ghosts = false"] and bool(hashes["no key"])
    print(f"{w} x {h}, {args.spp} spp, Cornell box + a point light, uncoated double Gauss, best of {args.reps}\n")
    print("| config | seconds |\n|---|---|")
    for name, s in best.items():
        print(f"| {name} | {s:.2f} |")
    print(f"\nratio ghosts = false / no key: {best['ghosts = false'] / best['no key']:.3f}; "
          f"the same compiled kernels: {same} ({len(hashes['no key'])} kernels)")
    print(f"ratio ghosts = true / ghosts = false: {best['ghosts = true'] / best['ghosts = false']:.3f}; "
          f"the ghost pass alone {ghost_pass:.2f} s ({args.rays} rays per path), its first run (compiling) {first_pass:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
