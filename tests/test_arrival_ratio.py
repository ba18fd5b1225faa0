"""The maze summary's arrival ratio: the arrival step over the scripted controller's time to the goal
reached, per run the mean over its start cells, against a hand computation."""

from __future__ import annotations

import pytest

from sb3_delayed.experiments.maze_summary import arrival_ratio_markdown, arrival_ratio_rows


def test_arrival_ratio_against_the_scripted_times(tmp_path):
    geometry = tmp_path / "geometry.csv"
    geometry.write_text(
        "# scripted controller\n"
        "maze,row,col,cells_to_best,cells_to_deceptive,steps_to_best,steps_to_deceptive,sac_prefers,gsac_prefers\n"
        "UMaze,1,1,1,5,10,50,best,best\n"
        "UMaze,1,2,2,4,20,40,deceptive,best\n"
    )
    per_cell = (
        "# the command\n"
        "maze,algo,seed,row,col,mean_return,best_share,deceptive_share,arrival_step\n"
        "UMaze,sac,0,1,1,1.0,1.0,0.0,15.0\n"  # best goal: 15 / 10
        "UMaze,sac,0,1,2,0.8,0.2,0.8,60.0\n"  # mostly the deceptive goal: 60 / 40
        "UMaze,sac,1,1,1,0.0,0.0,0.0,\n"  # no arrival: left out
        "UMaze,gsac,0,1,2,1.0,0.6,0.4,20.0\n"  # mostly the best goal: 20 / 20
    )
    rows = arrival_ratio_rows(per_cell, geometry)
    by_run = {(row["algo"], row["seed"]): row for row in rows}
    assert set(by_run) == {("sac", "0"), ("gsac", "0")}
    assert by_run[("sac", "0")]["arrival_ratio"] == pytest.approx((1.5 + 1.5) / 2)
    assert by_run[("sac", "0")]["cells"] == 2 and by_run[("gsac", "0")]["arrival_ratio"] == 1.0
    table = arrival_ratio_markdown(rows, {"sac": "SAC (gamma 0.99)", "gsac": "GSAC default", "other": "x"})
    assert "| SAC (gamma 0.99) | 1 | 1.50 [1.50, 1.50] |" in table and "| x |" not in table
    assert arrival_ratio_rows(per_cell, tmp_path / "missing.csv") == []
