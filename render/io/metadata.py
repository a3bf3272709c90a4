"""The per-frame JSON and its atomic writing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .atomic import write_text


def _plain(x):
    """JSON-safe copy: numpy to Python, non-finite floats to strings."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return _plain(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else "-inf" if x < 0 else "nan"
    return x


def write_json(path: str | Path, data: dict) -> None:
    write_text(path, json.dumps(_plain(data), indent=2, sort_keys=False) + "\n")
