"""The sweep's table: one row per target and lens setting, written as ``dof_table.csv``."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable
from dataclasses import astuple, dataclass, fields
from pathlib import Path

from ..io.atomic import write_text


@dataclass(frozen=True)
class DofRow:
    """One target seen through one lens setting.

    Attributes
    ----------
    f_number, focus_distance_m, depth_m : float
        Lens setting and the target's camera-space depth (metres).
    predicted_blur_px : float
        Thin-lens blur-circle diameter ``(f/N) fx |1/z - 1/s_o|`` (pixels,
        this panel's ``fx``).
    measured_blur_px : float
        Measured from the rendered image (:mod:`render.dof.measure`); NaN when
        the blur disk does not fit its window.
    target : str
        Scene object name.
    source_diameter_px : float
        Diameter of the target's own sharp image (pixels), taken out of the measurement.
    coc_px : float
        Circle of confusion of the near/far limits (pixels).
    hyperfocal_m, near_m, far_m : float
        Hyperfocal distance and limits of acceptable sharpness of this setting
        (metres; ``far_m`` is ``inf`` when focused at or beyond the hyperfocal distance).
    """

    f_number: float
    focus_distance_m: float
    depth_m: float
    predicted_blur_px: float
    measured_blur_px: float
    target: str
    source_diameter_px: float
    coc_px: float
    hyperfocal_m: float
    near_m: float
    far_m: float


COLUMNS = [f.name for f in fields(DofRow)]


def _cell(value) -> str:
    return format(value, ".9g") if isinstance(value, float) else str(value)


def write_csv(path: str | Path, rows: Iterable[DofRow]) -> None:
    """Write ``rows`` (:class:`DofRow`) with a header of :data:`COLUMNS`, atomically.

    Floats have 9 significant digits; ``inf`` and ``nan`` are written as such.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for row in rows:
        w.writerow([_cell(v) for v in astuple(row)])
    write_text(path, buf.getvalue())
