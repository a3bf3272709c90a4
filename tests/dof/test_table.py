"""The sweep's table (render.dof.table): ``dof_table.csv`` read back by Python's csv module equals the rows.

Reference: the standard library's ``csv.DictReader`` and ``float()`` (so
spreadsheets and pandas read it the same way): every column of
:class:`DofRow` by name, floats to the 9 significant digits the writer
promises (relative 5e-9), ``inf`` and ``nan`` as such, text quoted where it
needs to be.
"""

from __future__ import annotations

import csv
import math
from dataclasses import fields

import pytest

from render.dof.table import COLUMNS, DofRow, write_csv

ROWS = [
    DofRow(1.4, 1.0, 0.6, 38.98765432101, 39.1234567891, "target_0_6m", 4.4999999, 1.0, 59.57, 0.9831, 1.0172),
    DofRow(11.0, 4.0, 8.0, 1.0 / 3.0, float("nan"), "disk, left \"A\"", 4.5, 1.0, 7.61, 2.626, float("inf")),
    DofRow(2.8, 2.0, 2.0, 0.0, 1e-12, "ünïcode", 4.5, 0.2, 29.8119048, 1.8812, 2.1413),
]


def read(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_columns_are_the_row_fields_in_order(tmp_path):
    write_csv(tmp_path / "t.csv", ROWS)
    with open(tmp_path / "t.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == COLUMNS == [f.name for f in fields(DofRow)]
    assert header[:5] == ["f_number", "focus_distance_m", "depth_m", "predicted_blur_px", "measured_blur_px"]


def test_round_trip(tmp_path):
    write_csv(tmp_path / "t.csv", ROWS)
    back = read(tmp_path / "t.csv")
    assert len(back) == len(ROWS)
    worst = 0.0
    for got, row in zip(back, ROWS):
        for f in fields(DofRow):
            want = getattr(row, f.name)
            if isinstance(want, str):
                assert got[f.name] == want
            elif math.isnan(want):
                assert got[f.name] == "nan" and math.isnan(float(got[f.name]))
            elif math.isinf(want):
                assert got[f.name] == "inf" and float(got[f.name]) == want
            else:
                assert float(got[f.name]) == pytest.approx(want, rel=5e-9, abs=0)
                worst = max(worst, abs(float(got[f.name]) / want - 1) if want else 0.0)
    print(f"CSV round trip: largest relative change {worst:.1e} (limit 5e-9: 9 significant digits)")
    # 9 digits, not more: the file stays readable (1/3 is not written to 17 digits)
    assert back[1]["predicted_blur_px"] == "0.333333333"


def test_the_file_is_replaced_whole(tmp_path):
    path = tmp_path / "t.csv"
    write_csv(path, ROWS)
    write_csv(path, ROWS[:1])
    assert len(read(path)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]  # no temporary left
    write_csv(path, [])
    assert path.read_text() == ",".join(COLUMNS) + "\n"
