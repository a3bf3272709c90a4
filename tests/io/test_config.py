"""The ``[outputs]`` schema (render.io.config): booleans only, unknown keys refused with their dotted key."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from render.io.config import OutputsCfg
from render.validation import validation_items
from tests.helpers import config_problems


def test_defaults_are_the_documented_ones():
    """DESIGN.md: exr, png, raw on; dng off (and the per-frame JSON on)."""
    defaults = OutputsCfg().model_dump()
    assert {k: defaults[k] for k in ("exr", "png", "raw", "dng", "metadata")} == {"exr": True, "png": True, "raw": True, "dng": False, "metadata": True}
    assert all(isinstance(v, bool) for v in defaults.values())


@pytest.mark.parametrize("value", [1, 0, "yes", "true", None, [True]])
def test_only_a_toml_boolean_is_a_boolean(value):
    """No coercion: ``exr = 1`` or ``png = "yes"`` is a mistake, not ``true``."""
    with pytest.raises(ValidationError) as e:
        OutputsCfg.model_validate({"exr": value})
    assert [key for key, _ in validation_items(e.value)] == ["exr"]
    assert config_problems({"outputs.png": value})[0][0] == "outputs.png"


def test_unknown_key_is_named():
    assert config_problems({"outputs.tiff": True}) == [("outputs.tiff", "unknown key")]


def test_every_switch_is_accepted_off():
    assert config_problems({f"outputs.{k}": False for k in ("exr", "png", "raw", "dng", "metadata")}) == []
