"""Shared test helpers: write small scenes and configs into a temporary folder."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def tmp_write(tmp_path):
    """``tmp_write("name.toml", text)`` writes a dedented file under tmp_path and returns its path."""

    def _w(name, text):
        return write(tmp_path / name, text)

    return _w
