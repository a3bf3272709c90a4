"""`render.cli.main` runs one-frame commands without the cyclic garbage collector and restores it after."""

from __future__ import annotations

import gc

import pytest

from render import cli

from .helpers import ROOT

CONFIG = str(ROOT / "configs" / "cornell_box.toml")


@pytest.fixture
def collector():
    was = gc.isenabled()
    yield
    gc.enable() if was else gc.disable()


@pytest.mark.parametrize("enabled", [True, False])
def test_main_restores_the_collector(enabled, collector):
    gc.enable() if enabled else gc.disable()
    assert cli.main(["check", CONFIG, "--quiet"]) == 0
    assert gc.isenabled() is enabled
    assert cli.main(["check", "no_such_config.toml"]) == 2  # a refusal restores it too
    assert gc.isenabled() is enabled


@pytest.mark.parametrize("command, collects", [("image", False), ("check", False), ("dof", True), ("dataset", True)])
def test_which_commands_collect(command, collects, collector, monkeypatch):
    """One frame: collector off while the command runs; many frames (dof sweep, dataset): on."""
    seen = []
    monkeypatch.setitem(cli.COMMANDS, command, lambda args: seen.append(gc.isenabled()) or 0)
    gc.enable()
    assert cli.main([command, CONFIG]) == 0
    assert seen == [collects]
    assert gc.isenabled()
