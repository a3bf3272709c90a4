"""Shared fixtures (helpers that tests import are in tests/helpers.py)."""

from __future__ import annotations

import pytest

from tests.helpers import write


@pytest.fixture
def tmp_write(tmp_path):
    """``tmp_write("name.toml", text)`` writes a dedented file under tmp_path and returns its path."""

    def _w(name, text):
        return write(tmp_path / name, text)

    return _w
