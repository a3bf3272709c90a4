"""Moving-object frames in S time slices against one slice (issue 3).

The Cornell box (pinhole, 256x192, 16 spp, max_depth 4) with its front
sphere moving sideways at 1 m/s and a still camera, rendered through the
real renderer (config -> Engine.radiance) as one frame of S = 16 time
slices and as one frame of a single slice (the same frame with the sphere
frozen at its mean pose), interleaved, warm kernels, the fastest of
``--reps`` runs each (the machine is shared: the fastest run is the least
disturbed one). Two shutters:

* global shutter, exposure 20 ms: every row gathers light in every slice, so
  every slice traces every ray: the ratio is the pure cost of slicing
  (moving the sphere through ``mi.traverse``, after which Mitsuba's next
  render rebuilds the acceleration structure, ~25 ms here; one render call
  per slice);
* rolling shutter, line time 30 us, exposure 2 ms: a slice is seen by the
  rows whose exposure overlaps it; the others' rays get weight 0 and stop at
  their first intersection (zero ray length).

The criterion is ``T(S slices) <= S x T(one slice) x 1.1``. The kernel
history of the first S-slice frame shows that the slices share one compiled
kernel.

Usage: ``make bench`` or ``.venv/bin/python bench/rolling_shutter.py [--reps N]``.
Prints a markdown table; writes bench/results/rolling_shutter.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"

W, H, SPP, SLICES = 256, 192, 16, 16
SHUTTERS = {"global shutter, 20 ms": (0.0, 0.02), "rolling shutter, 30 us/row, 2 ms": (30e-6, 0.002)}


def make_renderer(tmp: Path, line_time_s: float, exposure_s: float):
    from render.config import validate_frame
    from tests.helpers import engine

    raw = {
        "scene": {"file": str(ROOT / "scenes/cornell_box.toml"),
                  "objects": {"front_sphere": {"velocity_mps": [1.0, 0.0, 0.0]}}},
        "camera": {"width": W, "height": H, "fov_deg": 39.3, "position": [0.0, 1.0, 3.9], "look_at": [0.0, 1.0, 0.0]},
        "render": {"spp": SPP, "max_depth": 4, "time_slices": SLICES},
    }
    return engine(validate_frame(tmp / "bench.toml", raw), exposure_s, line_time_s)


def frame_time(r, slices: int) -> float:
    r.time_slices = slices
    r.set_camera(r.camera, r.exposure_s, r.line_time_s)
    counts = r.pass_counts(SPP)
    t0 = time.perf_counter()
    r.radiance(counts, list(range(len(counts))))
    return time.perf_counter() - t0


def kernel_use(r) -> dict:
    """Kernel history of one S-slice frame: launches, distinct kernels, compilations."""
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    try:
        frame_time(r, SLICES)
        jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    biggest = max(k["operation_count"] for k in jit)
    mega = [k for k in jit if k["operation_count"] == biggest]
    return {"launches": len(jit), "distinct": len({k["hash"] for k in jit}),
            "not_in_memory_cache": sum(not k["cache_hit"] for k in jit),
            "megakernel_launches": len(mega), "megakernel_hashes": len({k["hash"] for k in mega})}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    out = {"width": W, "height": H, "spp": SPP, "slices": SLICES, "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (lt, exposure) in SHUTTERS.items():
            r = make_renderer(Path(tmp), lt, exposure)
            kernels = kernel_use(r)  # the first S-slice frame of this scene: compiles what it needs once
            one, many = [], []
            for _ in range(args.reps):  # interleaved: the machine is shared
                one.append(frame_time(r, 1))
                many.append(frame_time(r, SLICES))
            t1, ts = min(one), min(many)
            out["cases"][name] = {"one_slice_s": t1, "s_slices_s": ts, "ratio_to_s_x_one": ts / (SLICES * t1),
                                  "rendered_slices": r.slice_metadata()["time_slices_rendered"], "kernels": kernels,
                                  "runs_one_s": one, "runs_s_s": many}
    print(f"{W}x{H}, {SPP} spp, Cornell box with a moving sphere, S = {SLICES} slices, fastest of {args.reps}\n")
    print("| shutter | one slice (s) | S slices (s) | S slices / (S x one) | kernels in the S-slice frame |")
    print("|---|---|---|---|---|")
    for name, c in out["cases"].items():
        k = c["kernels"]
        print(f"| {name} | {c['one_slice_s']:.3f} | {c['s_slices_s']:.3f} | {c['ratio_to_s_x_one']:.3f} | "
              f"{k['launches']} launches of {k['distinct']} kernels, {k['not_in_memory_cache']} compiled or loaded; "
              f"path tracer {k['megakernel_launches']} launches, {k['megakernel_hashes']} kernel |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "rolling_shutter.json").write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
