"""The criteria screen of the every-step mazes: margins against closed forms, contested cells only."""

import csv
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import maze_criteria  # noqa: E402

GEOMETRY = """# scripted controller
maze,row,col,cells_to_best,cells_to_deceptive,steps_to_best,steps_to_deceptive,sac_prefers,gsac_prefers
UMaze,6,2,12,1,64,7,deceptive,best
UMaze,2,5,1,12,7,64,best,best
UMaze,6,5,9,4,48,22,deceptive,best
"""


def test_margins_match_closed_forms(tmp_path):
    (tmp_path / "geometry.csv").write_text(GEOMETRY)
    rows = maze_criteria.main(["--out", str(tmp_path)])
    # contested cells only, nearest the best goal first, every criterion for each
    cells = [(r["row"], r["col"]) for r in rows if r["criterion"] == "gamma 0.99"]
    assert cells == [("6", "5"), ("6", "2")]
    assert len(rows) == 2 * len(maze_criteria.criteria())

    def value(criterion, col):
        (row,) = [r for r in rows if r["criterion"] == criterion and r["col"] == col]
        return row

    # geometric: tails g^k / (1 - g), so the margin is g^(t_best - t_deceptive) / 0.8 - 1
    for gamma in (0.99, 0.995, 0.997):
        for col, (t_best, t_deceptive) in (("5", (48, 22)), ("2", (64, 7))):
            expected = gamma ** (t_best - t_deceptive) / 0.8 - 1
            assert value(f"gamma {gamma}", col)["margin"] == pytest.approx(expected, abs=1e-4)

    # Phi_1 with equal gammas: sum_{t>=k} (t+1) g^t = g^k ((k+1) / (1-g) + g / (1-g)^2)
    def phi_tail(k, g=0.99):
        return g**k * ((k + 1) / (1 - g) + g / (1 - g) ** 2)

    expected = phi_tail(47) / (0.8 * phi_tail(21)) - 1
    assert value("Phi_1 (0.99, 0.99)", "5")["margin"] == pytest.approx(expected, abs=1e-4)
    assert (
        value("gamma 0.99", "2")["prefers"] == "deceptive" and value("gamma 0.997", "2")["prefers"] == "best"
    )
    lines = (tmp_path / "criteria_margins.csv").read_text().splitlines()
    assert lines[0].startswith("# python benchmarks/maze_criteria.py")
    assert len(list(csv.DictReader(lines[1:]))) == len(rows)
