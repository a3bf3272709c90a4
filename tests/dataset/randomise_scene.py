"""A small scene for the randomiser tests: a floor, a ball, a metal box, a textured poster, a principled vase, three lights, two envmaps, two textures.

Everything is written into a test's folder (the envmaps as 16 x 32 EXRs, the
textures as 8 x 8 PNGs), with a dataset config that varies every randomiser
key of docs/dataset.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.helpers import write

SCENE = """
[[objects]]
name = "floor"
shape = "rectangle"
size = [6.0, 6.0]
rotation_deg = [-90.0, 0.0, 0.0]
material = { type = "diffuse", color = [0.5, 0.5, 0.5] }
[[objects]]
name = "ball"
shape = "sphere"
radius = 0.3
position = [0.0, 0.3, 0.0]
material = { type = "plastic", color = [0.8, 0.2, 0.2] }
[[objects]]
name = "metal"
shape = "box"
size = [0.3, 0.3, 0.3]
position = [0.8, 0.15, 0.0]
material = { type = "rough_conductor", roughness = 0.2 }
[[objects]]
name = "poster"
shape = "rectangle"
size = [1.0, 1.0]
position = [0.0, 0.8, -1.5]
material = { type = "diffuse", color = { type = "image", file = "tex/a.png" } }
[[objects]]
name = "vase"
shape = "cylinder"
radius = 0.15
length = 0.5
position = [-0.7, 0.0, -0.3]
rotation_deg = [-90.0, 0.0, 0.0]
material = { type = "principled", base_color = [0.7, 0.6, 0.2], metallic = 0.5, roughness = 0.4 }
[[lights]]
name = "key"
type = "point"
position = [1.0, 3.0, 1.0]
intensity = [10.0, 10.0, 10.0]
[[lights]]
name = "spot"
type = "spot"
position = [-1.0, 3.0, 1.0]
look_at = [0.0, 0.0, 0.0]
intensity = [20.0, 20.0, 20.0]
[[lights]]
name = "sky"
type = "envmap"
file = "env/a.exr"
"""

CONFIG = """
seed = {seed}
[scene]
file = "scene.toml"
[camera]
width = 64
height = 48
fov_deg = 50.0
position = [0.0, 1.5, 3.0]
look_at = [0.0, 0.3, 0.0]
[render]
spp = 2
max_depth = 3
threads = 1
[dataset]
frames = {frames}
[dataset.vary]
"scene.lights.key.position" = {{ sphere_cap = {{ centre = [0.0, 0.0, 0.0], radius_m = [2.5, 3.5], polar_max_deg = 60.0 }} }}
"scene.lights.key.temperature_k" = {{ uniform = [2500.0, 8000.0] }}
"scene.lights.key.intensity" = {{ uniform = [[5.0, 5.0, 5.0], [20.0, 20.0, 20.0]] }}
"scene.lights_on" = {{ subset = {{ of = ["key", "spot"], count = [1, 2] }} }}
"scene.lights.spot.position" = {{ sphere_cap = {{ centre = [0.0, 0.0, 0.0], radius_m = 3.0, polar_max_deg = 45.0 }} }}
"scene.environment.file" = {{ files = "env/*.exr" }}
"scene.environment.rotation_deg" = {{ uniform = [0.0, 360.0] }}
"scene.environment.scale" = {{ log_uniform = [0.5, 2.0] }}
"scene.objects.ball.material.color" = {{ hsv = {{ hue_deg = [0.0, 360.0], saturation = [0.5, 1.0], value = [0.3, 0.9] }} }}
"scene.objects.metal.material.roughness" = {{ uniform = [0.05, 0.6] }}
"scene.objects.poster.material.color.file" = {{ files = "tex/*.png" }}
"scene.objects.vase.material.base_color" = {{ hsv = {{ value = [0.4, 0.9] }} }}
"scene.objects.vase.material.metallic" = {{ uniform = [0.0, 1.0] }}
"scene.objects.vase.material.roughness" = {{ uniform = [0.1, 0.9] }}
{extra}
"""


def write_assets(folder: Path) -> None:
    """Two envmaps (a warm and a cool sky, 16 x 32) and two textures (8 x 8 stripes) in ``folder``."""
    import cv2

    from render.io.exr import write_exr

    (folder / "env").mkdir(parents=True, exist_ok=True)
    (folder / "tex").mkdir(parents=True, exist_ok=True)
    rows = np.linspace(1.0, 0.2, 16, dtype=np.float32)[:, None] * np.ones((16, 32), np.float32)
    for name, rgb in (("a", (1.0, 0.8, 0.6)), ("b", (0.5, 0.7, 1.0))):
        write_exr(folder / "env" / f"{name}.exr", {c: rows * w for c, w in zip("RGB", rgb)})
    stripes = (np.arange(8)[None, :, None] % 2 * 200 + 30).astype(np.uint8) * np.ones((8, 1, 3), np.uint8)
    cv2.imwrite(str(folder / "tex" / "a.png"), stripes)
    cv2.imwrite(str(folder / "tex" / "b.png"), stripes[:, :, ::-1] // 2)


def write_dataset(folder: Path, frames: int = 4, seed: int = 3, extra: str = "", scene: str = SCENE) -> Path:
    """The scene, its assets and a dataset config varying every randomiser key; the config's path."""
    write_assets(folder)
    write(folder / "scene.toml", scene)
    return write(folder / "dataset.toml", CONFIG.format(seed=seed, frames=frames, extra=extra))
