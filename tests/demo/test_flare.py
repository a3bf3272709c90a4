"""``render demo flare --quick``: the ghosts move along the light's line, the 1-7 ghost across the axis, each at its paraxial centre."""

from __future__ import annotations

from render.cli import main
from render.demo import flare
from render.demo.base import read_csv


def test_quick_flare_ghosts_move_as_the_paraxial_analysis_says(tmp_path, capsys):
    out = tmp_path / "flare"
    assert main(["demo", "flare", "--quick", "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("flare: ")
    rows = read_csv(out / "measured.csv")
    assert {p.name for p in out.iterdir()} == {"figure.png", "measured.csv", "animation.gif"}
    for row in rows:
        assert abs(float(row["error"])) <= flare.TOLERANCE_PX, row
    # the light moves from left to right (-5 to +5 deg): the 1-3 ghost with it, the 1-7 ghost the other way
    by_pair = {}
    for row in rows:
        by_pair.setdefault(row["quantity"].split(",")[0], []).append(float(row["measured"]))
    same, opposite = by_pair["centre of the ghost of surfaces 1 and 3"], by_pair["centre of the ghost of surfaces 1 and 7"]
    assert same[0] < same[-1] and opposite[0] > opposite[-1]
