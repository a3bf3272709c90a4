"""The per-frame JSON (render.io.metadata): strict JSON that any reader takes, values unchanged.

Reference: Python's ``json`` module in strict mode (``parse_constant``
raising on the non-standard ``NaN`` / ``Infinity`` tokens, which most other
JSON readers refuse) and the numpy values the file was written from.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from render.io.metadata import write_json


def strict_load(path):
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(path.read_text("utf-8"), parse_constant=refuse)


def test_numpy_values_become_plain_json(tmp_path):
    K = np.array([[612.5, 0.25, 301.7], [0.0, 598.125, 255.1], [0.0, 0.0, 1.0]])
    data = {"K": K, "dist": np.zeros(5, np.float32), "width": np.int64(640), "seed": np.uint32(4294967295),
            "ok": np.bool_(True), "exposure_s": np.float32(0.01), "nested": {"t": (0.1, -0.2, 3.0)}}
    write_json(tmp_path / "f.json", data)
    back = strict_load(tmp_path / "f.json")
    assert back["K"] == K.tolist()  # float64 survives exactly (repr round trip)
    assert back["dist"] == [0.0] * 5 and back["width"] == 640 and back["seed"] == 4294967295
    assert back["ok"] is True and back["nested"]["t"] == [0.1, -0.2, 3.0]
    # a float32 is written as the double it converts to: exact, not rounded to 7 digits
    assert np.float32(back["exposure_s"]) == np.float32(0.01)


def test_non_finite_values_are_strings(tmp_path):
    """Background depth (+inf), far limit (inf), unmeasured blur (NaN): standard JSON has no such numbers."""
    write_json(tmp_path / "f.json", {"far_m": float("inf"), "low": -np.inf, "blur": np.float64("nan"),
                                     "row": np.array([1.0, np.inf, np.nan])})
    back = strict_load(tmp_path / "f.json")
    assert back == {"far_m": "inf", "low": "-inf", "blur": "nan", "row": [1.0, "inf", "nan"]}
    assert float(back["far_m"]) == float("inf")  # Python reads them back as floats


def test_keys_keep_their_order_and_become_strings(tmp_path):
    write_json(tmp_path / "f.json", {"z": 1, 3: "three", "a": 2})
    text = (tmp_path / "f.json").read_text()
    assert list(strict_load(tmp_path / "f.json")) == ["z", "3", "a"]
    assert text.endswith("}\n")


def test_a_value_json_cannot_hold_is_refused_and_leaves_no_file(tmp_path):
    with pytest.raises(TypeError):
        write_json(tmp_path / "f.json", {"camera": object()})
    assert list(tmp_path.iterdir()) == []
