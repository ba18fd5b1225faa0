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

    # counted up to the time limit T = 100: geometric tails (g^k - g^T) / (1 - g)
    for gamma in (0.99, 0.997):
        for col, (t_best, t_deceptive) in (("5", (48, 22)), ("2", (64, 7))):
            best, deceptive = (gamma ** (t - 1) - gamma**100 for t in (t_best, t_deceptive))
            expected = best / (0.8 * deceptive) - 1
            assert value(f"gamma {gamma}", col)["margin_within_limit"] == pytest.approx(expected, abs=1e-4)
    # the far goal pays for fewer steps before the limit: even gamma 0.997 prefers the deceptive goal there
    assert value("gamma 0.997", "5")["margin_within_limit"] < 0 < value("gamma 0.997", "5")["margin"]


def test_criteria_shapes(tmp_path):
    (tmp_path / "geometry.csv").write_text(GEOMETRY)
    maze_criteria.main(["--out", str(tmp_path)])
    lines = (tmp_path / "criteria_shape.csv").read_text().splitlines()
    assert lines[0].startswith("# python benchmarks/maze_criteria.py")
    shapes = {row["criterion"]: row for row in csv.DictReader(lines[1:])}
    assert list(shapes) == list(maze_criteria.criteria())
    # geometric: w(0) / mass = 1 - gamma, no hump, mean delay gamma / (1 - gamma)
    sac = shapes["gamma 0.99"]
    assert float(sac["present_weight"]) == pytest.approx(0.01) and float(sac["peak_over_present"]) == 1.0
    assert float(sac["mean_delay"]) == pytest.approx(99.0, abs=0.1) and sac["peak_step"] == "0"
    # Phi_1 = (t + 1) 0.99^t: mass 1e4, peak at t = 98 and 99 of 99 * 0.99^98 + ... = 100 * 0.99^99
    phi = shapes["Phi_1 (0.99, 0.99)"]
    assert float(phi["present_weight"]) == pytest.approx(1e-4)
    assert float(phi["peak_over_present"]) == pytest.approx(100 * 0.99**99, abs=1e-3)
    assert float(phi["mean_delay"]) == pytest.approx(198.0, abs=0.1)
    # Phi_0 + w Phi_1 lies between them, its hump growing with w
    humps = [float(shapes[f"Phi_0 + {w} Phi_1 (0.99, 0.99)"]["peak_over_present"]) for w in (0.02, 0.05, 0.1)]
    assert 1.0 < humps[0] < humps[1] < humps[2] < float(phi["peak_over_present"])
    assert all(row["contested_cells"] == "2" for row in shapes.values())
    assert shapes["gamma 0.997"]["prefer_best"] == "2" and shapes["gamma 0.99"]["prefer_best"] == "0"


def test_terminating_goals_one_weight_at_the_planned_arrival(tmp_path):
    (tmp_path / "geometry.csv").write_text(GEOMETRY)
    (tmp_path / "env_kwargs.json").write_text('{"goal_payment": "once_terminal"}')
    rows = maze_criteria.main(["--out", str(tmp_path)])

    def value(criterion, col):
        (row,) = [r for r in rows if r["criterion"] == criterion and r["col"] == col]
        return row

    # geometric (decreasing): arrive as soon as possible, margin g^(t_best - t_deceptive) / 0.8 - 1
    for gamma in (0.99, 0.997):
        row = value(f"gamma {gamma}", "2")
        assert (row["arrival_best"], row["arrival_deceptive"]) == (64, 7)
        assert row["margin"] == pytest.approx(gamma ** (64 - 7) / 0.8 - 1, abs=1e-4)
        assert row["margin_asap"] == pytest.approx(row["margin"], abs=1e-4)
    # Phi_0 + 0.1 Phi_1 = (1 + 0.1 (t + 1)) 0.99^t peaks at t = 88 and 89 (equal weights): both goals are
    # entered on arrival step 89 or 90, within the time limit of 100, and only the rewards differ
    row = value("Phi_0 + 0.1 Phi_1 (0.99, 0.99)", "2")
    assert row["arrival_best"] == row["arrival_deceptive"] in (89, 90)
    assert row["margin"] == pytest.approx(1 / 0.8 - 1, abs=1e-4)
    weight = lambda t: (1 + 0.1 * (t + 1)) * 0.99**t  # noqa: E731
    assert row["margin_asap"] == pytest.approx(weight(63) / (0.8 * weight(6)) - 1, abs=1e-4)
    assert weight(88) == pytest.approx(weight(89)) and weight(89) > max(weight(87), weight(90))
