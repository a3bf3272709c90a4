"""A small depth-of-field sweep config for the unit tests of render.dof (no rendering)."""

from __future__ import annotations

import copy

from tests.helpers import ROOT

#: 50 mm lens on a 36 mm wide, 240 px sensor (pitch 0.15 mm), looking at scenes/dof_row.toml
CONFIG = {
    "scene": {"file": str(ROOT / "scenes" / "dof_row.toml")},
    "camera": {"model": "thin_lens", "width": 240, "height": 120, "sensor_width_mm": 36.0,
               "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0], "up": [0.0, 1.0, 0.0],
               "lens": {"focal_length_mm": 50.0, "f_number": 2.8, "focus_distance_m": 2.0}},
    "render": {"spp": 4, "max_depth": 1},
    "dof": {"f_numbers": [2.8, 8.0], "focus_distances_m": [1.0, 4.0], "coc_px": 1.0, "gif_frames": 3, "gif_spp": 1},
}


def loaded(**dof):
    """The loaded config, ``dof`` keys replaced."""
    from render.api import load_config

    cfg = copy.deepcopy(CONFIG)
    cfg["dof"].update(dof)
    return load_config(cfg)


def hand_blur_px(f_number, focus_m, depth_m, width_px=240):
    """Thin lens, written out: c_px = (f/N) fx |1/z - 1/s_o|, fx = s_i / pitch, s_i = f s_o / (s_o - f)."""
    f, pitch = 0.050, 36e-3 / width_px
    s_i = f * focus_m / (focus_m - f)
    return (f / f_number) * (s_i / pitch) * abs(1.0 / depth_m - 1.0 / focus_m)
