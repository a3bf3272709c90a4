"""The ``[dof]`` schema (render.dof.config): sweep lists, targets and focus-pull limits, keys under ``dof.``."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from render.dof.config import DofCfg
from render.validation import validation_items
from tests.helpers import ROOT, config_problems

GOOD = {"f_numbers": [1.4, 2.8], "focus_distances_m": [2.0]}
#: a thin-lens camera on the dof_row scene, so that only the [dof] table can be wrong
THIN_LENS = {"scene": {"file": str(ROOT / "scenes" / "dof_row.toml")},
             "camera": {"model": "thin_lens", "width": 96, "height": 48, "sensor_width_mm": 36.0,
                        "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0], "up": [0.0, 1.0, 0.0],
                        "lens": {"focal_length_mm": 50.0, "f_number": 2.8, "focus_distance_m": 2.0}}}

BAD = [
    ({"f_numbers": [2.8, 2.8]}, "f_numbers", "must not repeat"),
    ({"f_numbers": []}, "f_numbers", "at least 1"),
    ({"f_numbers": [1.0] + [float(n) for n in range(2, 18)]}, "f_numbers", "at most 16"),
    ({"focus_distances_m": [2.0, -1.0]}, "focus_distances_m[1]", "> 0"),
    ({"targets": []}, "targets", "at least 1"),
    ({"targets": ["a", "a"]}, "targets", "must not repeat"),
    ({"coc_px": 0.0}, "coc_px", "> 0"),
    ({"gif_frames": 1}, "gif_frames", ">= 2"),
    ({"gif_frames": 121}, "gif_frames", "<= 120"),
    ({"gif_frame_ms": 10}, "gif_frame_ms", ">= 20"),
    ({"gif_focus_range_m": [1.0]}, "gif_focus_range_m", "at least 2"),
    ({"gif_spp": 0}, "gif_spp", ">= 1"),
    ({"sweep": True}, "sweep", "unknown key"),
]


@pytest.mark.parametrize("change, key, says", BAD, ids=[f"{b[1]}:{b[2]}" for b in BAD])
def test_bad_value_is_refused_with_its_key(change, key, says):
    with pytest.raises(ValidationError) as e:
        DofCfg.model_validate({**GOOD, **change})
    items = validation_items(e.value)
    assert [k for k, _ in items] == [key] and says in items[0][1], items
    problems = config_problems({f"dof.{k}": v for k, v in {**GOOD, **change}.items()}, base=THIN_LENS)
    assert [k for k, _ in problems] == [f"dof.{key}"], problems


def test_required_keys():
    with pytest.raises(ValidationError) as e:
        DofCfg.model_validate({})
    assert sorted(validation_items(e.value)) == [("f_numbers", "required key is missing"), ("focus_distances_m", "required key is missing")]


def test_good_table_loads_with_the_documented_defaults():
    assert config_problems({f"dof.{k}": v for k, v in GOOD.items()}, base=THIN_LENS) == []
    cfg = DofCfg.model_validate(GOOD)
    assert (cfg.gif_frames, cfg.gif_spp, cfg.gif_frame_ms) == (24, 64, 100)
    assert cfg.targets is cfg.coc_mm is cfg.coc_px is cfg.gif_f_number is cfg.gif_focus_range_m is None
    assert DofCfg.model_validate({**GOOD, "f_numbers": [float(n) for n in range(1, 17)]}).f_numbers[-1] == 16.0
