"""Sensor stage + image pipeline throughput at 1920x1080 (synthetic radiance, no render).

    .venv/bin/python bench/sensor_isp.py [--repeats N] [--render-share]

Prints Mpix/s of the whole stage (photometry, noise, ADC, white balance,
demosaicing, colour, sRGB encoding) for each demosaicing method, the time of
each part, and with ``--render-share`` the stage's share of a 64 spp frame:
the Cornell box is rendered at 160x120 and 64 spp and its time per pixel
scaled to 1920x1080 (render time is linear in the pixel count).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from render.camera.model import CameraModel  # noqa: E402
from render.config import IspCfg, SensorCfg  # noqa: E402
from render.isp.encode import srgb_8bit  # noqa: E402
from render.isp.pipeline import develop  # noqa: E402
from render.seeds import FrameSeeds  # noqa: E402
from render.sensor.channels import rgb_channels  # noqa: E402
from render.sensor.model import simulate  # noqa: E402

W, H = 1920, 1080


def synthetic_radiance() -> np.ndarray:
    """A smooth colour gradient times a fine texture, band radiance ~0.05-1 W m^-2 sr^-1."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    tex = 0.6 + 0.4 * np.sin(u * 0.37) * np.cos(v * 0.23)
    return np.stack([(u / W) * tex, (v / H) * tex, (1 - u / W) * tex], axis=2).astype(np.float32) + np.float32(0.05)


def camera() -> CameraModel:
    K = np.array([[1500.0, 0.0, (W - 1) / 2], [0.0, 1500.0, (H - 1) / 2], [0.0, 0.0, 1.0]])
    return CameraModel("pinhole", W, H, K, np.zeros(8), np.eye(3), np.zeros(3))


def time_stage(radiance, cam, sensor, isp, repeats):
    """Best-of-``repeats`` seconds of (sensor, ISP, encoding)."""
    best = None
    channels = rgb_channels()
    for k in range(repeats):
        t0 = time.perf_counter()
        frame = simulate(radiance, cam, sensor, FrameSeeds(0, k).noise_rng(), channels)
        t1 = time.perf_counter()
        linear, _ = develop(frame, isp, channels)
        t2 = time.perf_counter()
        srgb_8bit(linear)
        t3 = time.perf_counter()
        parts = (t1 - t0, t2 - t1, t3 - t2)
        best = parts if best is None or sum(parts) < sum(best) else best
    return best


def render_seconds_per_pixel() -> float:
    """Seconds per pixel of the Cornell box at 64 spp (160x120, kernel compiled before timing)."""
    from render.api import load_config
    from render.frame import open_engine

    root = Path(__file__).resolve().parents[1]
    loaded = load_config(root / "configs" / "cornell_box.toml", {"camera.width": 160, "camera.height": 120, "render.spp": 64})
    engine = open_engine(loaded)
    counts = engine.pass_counts(64)
    seeds = FrameSeeds(0).mitsuba(len(counts))
    engine.radiance(counts, seeds)  # compile
    t0 = time.perf_counter()
    engine.radiance(counts, seeds)
    return (time.perf_counter() - t0) / (160 * 120)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--render-share", action="store_true")
    args = ap.parse_args()
    radiance, cam = synthetic_radiance(), camera()
    sensor = SensorCfg(exposure_s="auto")
    time_stage(radiance[:64, :64], CameraModel("pinhole", 64, 64, cam.K, cam.dist, cam.R, cam.t), sensor, IspCfg(), 1)  # imports
    mpix = W * H / 1e6
    results = {}
    for method in ("bilinear", "malvar2004", "menon2007"):
        s, i, e = time_stage(radiance, cam, sensor, IspCfg(demosaic=method), args.repeats)
        total = s + i + e
        results[method] = total
        print(f"{method:>10}: {mpix / total:6.2f} Mpix/s  ({total:.3f} s: sensor {s:.3f}, ISP {i:.3f}, sRGB {e:.3f})")
    if args.render_share:
        render_1080p = render_seconds_per_pixel() * W * H
        print(f"render 64 spp at 1920x1080 (scaled from 160x120): {render_1080p:.1f} s")
        for method, total in results.items():
            print(f"{method:>10}: {100 * total / (render_1080p + total):.1f} % of the frame time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
