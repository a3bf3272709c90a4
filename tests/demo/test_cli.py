"""``render demo``'s command line: the list, bad names, and edited configs that make a demonstration impossible.

An edited copy of a shipped demo config (``--config``) that asks for
something the demonstration cannot show must be refused before anything is
rendered: exit status 2, one line naming the file and the dotted key, and
no output folder.
"""

from __future__ import annotations

import pytest

from render.cli import main
from render.demo import command, registry, run
from render.demo.base import DemoCfg, picture_problems
from tests.helpers import ROOT

CONFIGS = ROOT / "configs" / "demos"


def test_list_prints_one_line_per_demo(capsys):
    assert main(["demo", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(registry.DEMOS)
    for line, name in zip(lines, registry.DEMOS):
        assert line.split(None, 1)[1] == registry.demo_module(name).CONCEPT


@pytest.mark.parametrize("argv, message", [
    (["demo"], "give a demonstration NAME"),
    (["demo", "nope"], "unknown demonstration 'nope'"),
    (["demo", "fov", "--list"], "--list takes no NAME"),
])
def test_bad_command_lines_exit_2(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_every_demo_has_its_shipped_config():
    for name in registry.DEMOS:
        assert run.default_config(name) == CONFIGS / f"{name}.toml" or run.default_config(name).resolve() == (CONFIGS / f"{name}.toml").resolve()
    assert command.DEFAULT_OUT.as_posix() == "outputs/demos"


@pytest.mark.parametrize("name", list(registry.DEMOS))
def test_render_check_accepts_every_demo_config(name, capsys):
    """A demo config is a frame config like any other (its [demo] table is the demo's)."""
    assert main(["check", str(CONFIGS / f"{name}.toml")]) == 0
    assert ": ok" in capsys.readouterr().out


def edited(tmp_path, name: str, old: str, new: str):
    """The shipped config of ``name`` with ``old`` replaced by ``new``, its scenes found from tmp_path."""
    text = (CONFIGS / f"{name}.toml").read_text()
    assert old in text, old
    text = text.replace(old, new).replace('"../../scenes/', f'"{ROOT / "scenes"}/')
    path = tmp_path / f"{name}_edited.toml"
    path.write_text(text)
    return path


def refused(tmp_path, capsys, name: str, old: str, new: str):
    """Run demo ``name`` --quick on its config edited (:func:`edited`): it must exit 2 with no traceback and write nothing. ``(config, stderr)``."""
    config = edited(tmp_path, name, old, new)
    out = tmp_path / "out"
    assert main(["demo", name, "--config", str(config), "--out", str(out), "--quick"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert not out.exists()  # nothing written
    return config, err


#: (demo, text in its config, replacement, the key the refusal must name)
IMPOSSIBLE = [
    # a telephoto so long that fewer than 6 squares of the ruler fit across the picture
    ("fov", "focal_lengths_mm = [24.0, 50.0, 200.0]", "focal_lengths_mm = [24.0, 50.0, 2000.0]", "demo.focal_lengths_mm[2]"),
    ("fov", "focal_lengths_mm = [24.0, 50.0, 200.0]", "focal_lengths_mm = [24.0, -50.0]", "demo.focal_lengths_mm[1]"),
    # barrel distortion so strong that the lens folds over inside the picture: no ray for the corners
    ("distortion", "k1 = [-0.25, -0.12, 0.0, 0.12, 0.25]", "k1 = [-0.6, 0.0, 0.25]", "demo.k1[0]"),
    # pincushion pushing the board out of the picture: the detector cannot see it whole
    ("distortion", "k1 = [-0.25, -0.12, 0.0, 0.12, 0.25]", "k1 = [-0.25, 0.0, 2.0]", "demo.k1[2]"),
    # lines that are not parallel: there is nothing to demonstrate
    ("orthographic", 'lines = ["edge_line_left", "edge_line_right"]', 'lines = ["edge_line_left", "house_0_door"]', "demo.lines"),
    ("orthographic", 'lines = ["edge_line_left", "edge_line_right"]', 'lines = ["edge_line_left", "centre_line", "edge_line_right"]', "demo.lines"),
    ("orthographic", "orthographic_width_m = 48.0", "orthographic_width_m = -48.0", "demo.orthographic_width_m"),
    # an orthographic picture so wide that the road is a sliver: too few pixels across a line
    ("orthographic", "orthographic_width_m = 48.0", "orthographic_width_m = 4800.0", "demo.orthographic_width_m"),
    # an exposure that saturates the flat field: the fall-off would be clipped
    ("vignetting", "exposure_s = 0.006", "exposure_s = 0.05", "sensor.exposure_s"),
    ("vignetting", "bin_deg = 2.5", "bin_deg = 2.5\nnope = 1", "demo.nope"),
    # a dolly zoom through the subject: the focal length f0 d / d0 would go negative
    ("dolly_zoom", "end_distance_m = 9.0", "end_distance_m = -2.0", "demo.end_distance_m"),
    # backing away until the far wall's ruler is out of view
    ("dolly_zoom", "end_distance_m = 9.0", "end_distance_m = 40.0", "demo.end_distance_m"),
    # a focus distance inside the focal length: nothing can be in focus
    ("dof", "focus_distances_m = [1.0, 2.0, 4.0]", "focus_distances_m = [1.0, 0.04]", "dof.focus_distances_m[1]"),
    # a photograph focused inside the focal length, and a focus pull that runs backwards
    ("dof", "picture_settings = [[1.4, 2.84], [1.4, 4.2], [11.0, 2.84]]", "picture_settings = [[1.4, 2.84], [1.4, 0.03]]", "demo.picture_settings[1]"),
    ("dof", "pull_focus_m = [2.2, 4.4]", "pull_focus_m = [4.4, 2.2]", "demo.pull_focus_m"),
]


@pytest.mark.parametrize("name, old, new, key", IMPOSSIBLE)
def test_impossible_demonstration_exits_2_naming_the_key(name, old, new, key, tmp_path, capsys):
    config, err = refused(tmp_path, capsys, name, old, new)
    assert f"{config}: {key}: " in err, err


#: (demo, text in its config, replacement naming an object the scene lacks, the key the refusal must name, where it looked)
MISSING_OBJECTS = [
    ("orthographic", 'lines = ["edge_line_left", "edge_line_right"]', 'lines = ["edge_line_left", "nope"]', "demo.lines[1]", "the scene"),
    ("fov", 'rulers = ["ruler_back", "ruler_left", "ruler_right"]', 'rulers = ["ruler_back", "nope", "ruler_right"]', "demo.rulers[1]", "the scene"),
    ("dolly_zoom", 'subject = "staff"', 'subject = "nope"', "demo.subject", "the scene"),
    ("distortion", 'board = "board"', 'board = "nope"', "demo.board", "the scene"),
    ("vanishing_points", 'box = "building"', 'box = "nope"', "demo.box", "the scene"),
    ("aliasing", "oversampling = 5 ", 'board = "nope"\noversampling = 5 ', "demo.board", "the scene"),
    ("rolling_shutter", 'fence_boards = "board_"', 'fence_boards = "board_"\nhub = "nope"', "demo.hub", "the propeller scene"),
    ("rolling_shutter", 'fence_boards = "board_"', 'fence_boards = "board_"\nblades = ["blade_0", "nope"]', "demo.blades[1]", "the propeller scene"),
]


@pytest.mark.parametrize("name, old, new, key, where", MISSING_OBJECTS)
def test_a_demo_naming_a_missing_object_exits_2(name, old, new, key, where, tmp_path, capsys):
    config, err = refused(tmp_path, capsys, name, old, new)
    assert f"{config}: {key}: no object named 'nope' in {where}" in err, err


def test_demo_schema_keys():
    with pytest.raises(ValueError):
        DemoCfg.model_validate({"quick": {"demo.quick.x": 1}})
    assert picture_problems(type("C", (), {"picture_position": [0, 0, 0], "picture_look_at": None})())
