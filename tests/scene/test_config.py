"""The ``[scene]`` table of a config (render.scene.config): a usable file name, overrides as tables."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from render.scene.config import SceneCfg
from render.validation import validation_items
from tests.helpers import ROOT, config_problems


@pytest.mark.parametrize("file, says", [("", "must not be empty"), ("a\x00b.toml", "NUL"), (3, "string")])
def test_file_must_be_a_usable_name(file, says):
    with pytest.raises(ValidationError) as e:
        SceneCfg.model_validate({"file": file})
    ((key, message),) = validation_items(e.value)
    assert key == "file" and says in message
    ((key, message),) = config_problems({"scene.file": file})
    assert key == "scene.file" and says in message


def test_file_is_required():
    assert config_problems({}, base={"camera": {"fx": 60.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0]}}) \
        == [("scene", "required key is missing")]


def test_overrides_must_be_tables_of_fields():
    with pytest.raises(ValidationError) as e:
        SceneCfg.model_validate({"file": "s.toml", "objects": {"ball": 0.5}})
    assert [k for k, _ in validation_items(e.value)] == ["objects.ball"]


def test_a_missing_file_is_named_with_its_resolved_path():
    ((key, message),) = config_problems({"scene.file": "no_such_scene.toml"})
    assert key == "scene.file" and message.startswith("no such file") and "no_such_scene.toml" in message


def test_valid_table_keeps_the_overrides():
    cfg = SceneCfg.model_validate({"file": str(ROOT / "scenes" / "cornell_box.toml"), "objects": {"a": {"radius": 0.2}}})
    assert cfg.objects == {"a": {"radius": 0.2}}
    assert SceneCfg.model_validate({"file": "x.toml"}).objects == {}
