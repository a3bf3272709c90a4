"""What diffraction across the field (``camera.lens.diffraction_psf = "field"``) adds to a frame.

The Cornell box through the 50 mm double Gauss (configs/lenses/double_gauss_50mm.toml,
RGB variant, 1920 x 1080 on its 24 mm wide sensor: 12.5 um pixels) with a
``[sensor]``, three ways side by side in one process (interleaved, best of
``--reps``): no diffraction, the single Airy kernel (``diffraction = true``)
and the field-varying kernels (``diffraction_psf = "field"``, default
tiles). The time is the whole frame (``FramePipeline.frame``: render,
sensor stage, ISP, labels), kernel compilation excluded; the field kernels
are built once per lens setting and kept (a dataset's frames share them),
so their build is reported apart, once, on a fresh cache; and the
convolutions alone are timed on a 1080p image (best of 3), which the
machine's load disturbs less than whole frames.

Usage
-----
    .venv/bin/python bench/field_psf.py [--reps 2] [--size 1920x1080] [--spp 16] [--f-number 2.0]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from lens import double_gauss_raw  # bench/lens.py: this script's folder is on sys.path

    from render.api import load_config
    from render.frame import FramePipeline
    from render.sensor import field_psf

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--f-number", type=float, default=2.0)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    raw = double_gauss_raw(w, h, args.spp)
    raw["camera"]["lens"]["f_number"] = args.f_number
    raw["sensor"] = {"exposure_s": "auto", "pixel_pitch_um": raw["camera"]["sensor_width_mm"] / w * 1e3}
    settings = {"no diffraction": {}, "Airy kernel": {"diffraction": True}, "field kernels": {"diffraction": True, "diffraction_psf": "field"}}
    loaded, pipelines = {}, {}
    for name, lens in settings.items():
        cfg = copy.deepcopy(raw)
        cfg["camera"]["lens"].update(lens)
        loaded[name] = load_config(cfg)
        pipelines[name] = FramePipeline(loaded[name])
    cam = loaded["field kernels"].camera
    field_psf._CACHE.clear()
    t0 = time.perf_counter()
    fp = field_psf.cached_field_psfs(cam.lens_system, None, cam.diffraction_tiles)
    build_s = time.perf_counter() - t0
    for name, p in pipelines.items():  # compile first
        p.frame(loaded[name])
    best = {k: float("inf") for k in pipelines}
    for _ in range(args.reps):
        for name, p in pipelines.items():
            t0 = time.perf_counter()
            p.frame(loaded[name])
            best[name] = min(best[name], time.perf_counter() - t0)
    # the convolutions alone, on the same image size (the frame times above vary with the machine's load)
    from render.sensor import diffraction
    from render.sensor.model import diffraction_psfs

    sensor = loaded["Airy kernel"].cfg.sensor
    airy = diffraction_psfs(loaded["Airy kernel"].camera, sensor, _rgb())
    image = np.random.default_rng(0).random((h, w, 3))
    conv = {"Airy kernel": float("inf"), "field kernels": float("inf")}
    for _ in range(3):
        t0 = time.perf_counter()
        diffraction.apply(image, airy)
        conv["Airy kernel"] = min(conv["Airy kernel"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        fp.apply(image)
        conv["field kernels"] = min(conv["field kernels"], time.perf_counter() - t0)
    print(f"{w} x {h}, {args.spp} spp, f/{args.f_number:g}, Cornell box through the double Gauss, best of {args.reps}; "
          f"field kernels: {len(fp.nodes_u)} x {len(fp.nodes_v)} nodes, half-width {fp.half_width} px, built once in {build_s:.2f} s\n")
    print("| diffraction | frame seconds | ratio to the Airy kernel | ratio to none |\n|---|---|---|---|")
    for name, s in best.items():
        print(f"| {name} | {s:.2f} | {s / best['Airy kernel']:.3f} | {s / best['no diffraction']:.3f} |")
    print(f"\nthe convolution alone (best of 3): Airy kernel {conv['Airy kernel']:.2f} s, field kernels {conv['field kernels']:.2f} s "
          f"= {100 * conv['field kernels'] / best['no diffraction']:.1f} % of the frame without diffraction")
    return 0


def _rgb():
    from render.sensor.channels import rgb_channels

    return rgb_channels()


if __name__ == "__main__":
    sys.exit(main())
