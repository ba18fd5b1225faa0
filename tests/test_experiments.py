"""The tabular experiments run end to end on reduced grids and agree with independent computations."""

from __future__ import annotations

import csv
from math import comb

import numpy as np
import pytest

from sb3_delayed.envs.grid_maze import GridUMazeEnv
from sb3_delayed.experiments import blackwell, h_close, phi_coefficients, stationary, value_maps
from sb3_delayed.experiments.common import best_average_reward


def read_csv(path):
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        return reader.fieldnames, list(reader)


def optimal_values(
    next_state: np.ndarray, rewards: np.ndarray, gamma: float, sweeps: int = 5000
) -> np.ndarray:
    """gamma-optimal state values of a deterministic MDP by value iteration (independent of the solvers)."""
    values = np.zeros(next_state.shape[0])
    for _ in range(sweeps):
        values = (rewards + gamma * values[next_state]).max(axis=1)
    return values


def test_phi_coefficients_equal_gammas_negative_binomial(tmp_path):
    phi_coefficients.main(
        ["--out", str(tmp_path), "--max-delay", "3", "--horizon", "50", "--equal", "--gamma", "0.9"]
    )
    header, rows = read_csv(tmp_path / "phi_coefficients.csv")
    assert header == ["t", "D0", "D1", "D2", "D3"] and len(rows) == 50
    for row in rows[::7]:
        t = int(row["t"])
        for delay in range(4):
            # equal discounts: Phi_D(t) = C(t+D, D) gamma^t, of mass (1-gamma)^-(D+1)
            expected = comb(t + delay, delay) * 0.9**t * 0.1 ** (delay + 1)
            assert float(row[f"D{delay}"]) == pytest.approx(expected, rel=1e-5)
    assert (tmp_path / "phi_coefficients.png").stat().st_size > 0
    assert "phi_coefficients" in (tmp_path / "phi_coefficients_command.txt").read_text()


def test_value_maps_geometric_deceived_delayed_not(tmp_path):
    value_maps.main(["--out", str(tmp_path), "--delay", "5"])
    header, rows = read_csv(tmp_path / "value_maps.csv")
    env = GridUMazeEnv()
    assert len(rows) == env.n_states
    others = [row for row in rows if int(row["state"]) not in (env.best_state, env.deceptive_state)]
    # the environment's point: gamma = 0.99 is deceived from some cells, the delayed criterion from none
    assert sum(row["geometric_goal"] == "deceptive" for row in others) > 0.4 * len(others)
    assert all(row["delayed_goal"] == "best" for row in others)
    # geometric values: (1 - gamma) V*(s) from plain value iteration
    expected = 0.01 * optimal_values(env.next_state, env.cell_rewards[:, None], 0.99)
    got = np.array([float(row["geometric_value"]) for row in rows])
    np.testing.assert_allclose(got, expected, atol=2e-6)
    assert (tmp_path / "value_maps.png").stat().st_size > 0 and (tmp_path / "mazes.png").stat().st_size > 0


def test_stationary_reduced(tmp_path):
    stationary.main(["--out", str(tmp_path), "--mazes", "umaze", "--delays", "0-1", "--runs", "1"])
    header, rows = read_csv(tmp_path / "stationary.csv")
    assert header == stationary.COLUMNS
    assert len(rows) == 2 * 2
    assert {(row["delay"], row["init"]) for row in rows} == {
        ("0", "geometric"),
        ("0", "random"),
        ("1", "geometric"),
        ("1", "random"),
    }
    # D = 0 from the gamma-optimal start: the weighted return is the mean optimal value, normalised
    env = GridUMazeEnv()
    values = optimal_values(env.next_state, env.cell_rewards[:, None], 0.99)
    expected = values.mean() * 0.01 / (1 - 0.99**4000)
    for row in rows:
        if row["delay"] == "0":  # ordinary policy iteration converges to the optimum from any start
            assert row["converged"] == "True"
            assert float(row["weighted_return"]) == pytest.approx(expected, abs=2e-6)
        assert -1.0 <= float(row["average_reward"]) <= 1.0
    # the ceiling drawn in the figure bounds every run, and D = 1 reaches it on the U-maze
    ceiling = best_average_reward("umaze")
    assert all(float(row["average_reward"]) <= ceiling + 1e-12 for row in rows)
    assert max(float(row["average_reward"]) for row in rows if row["delay"] == "1") == pytest.approx(ceiling)
    assert (tmp_path / "stationary.png").stat().st_size > 0


def test_h_close_reduced(tmp_path):
    h_close.main(
        [
            "--out",
            str(tmp_path),
            "--mazes",
            "umaze",
            "--delays",
            "5",
            "--horizons",
            "0,10",
            "--reference-runs",
            "1",
        ]
    )
    header, rows = read_csv(tmp_path / "h_close.csv")
    assert header == h_close.COLUMNS
    assert {(row["tail"], row["horizon"]) for row in rows} == {
        ("exact", "0"),
        ("exact", "10"),
        ("scaled", "0"),
        ("scaled", "10"),
    }
    for row in rows:
        assert -1.0 <= float(row["average_reward"]) <= 1.0 and -1.0 <= float(row["weighted_return"]) <= 1.0
    # with the exact tail, the planned value is the true value of the plan: the measured return must match
    from sb3_delayed.experiments.common import paper_discount
    from sb3_delayed.tabular import HCloseControl

    discount = paper_discount(5)
    plan = HCloseControl(GridUMazeEnv().to_mdp(), discount, 10, tail="exact").solve()
    row = next(row for row in rows if row["tail"] == "exact" and row["horizon"] == "10")
    expected = plan.value.mean() / discount.eta(4000).sum()
    assert float(row["weighted_return"]) == pytest.approx(expected, abs=2e-6)
    _, references = read_csv(tmp_path / "h_close_reference.csv")
    assert len(references) == 2 and {row["init"] for row in references} == {"geometric", "random"}
    assert (tmp_path / "h_close.png").stat().st_size > 0


@pytest.mark.parametrize("workers", [1, 2])
def test_blackwell_reduced(tmp_path, workers):
    blackwell.main(
        [
            "--out",
            str(tmp_path),
            "--delays",
            "0-1",
            "--exponents",
            "1-2",
            "--runs",
            "1",
            "--workers",
            str(workers),
        ]
    )
    header, rows = read_csv(tmp_path / "blackwell.csv")
    assert header == ["delay", "gamma", "run", "success", "converged", "n_iter", "seconds"]
    assert len(rows) == 2 * 2
    assert {(row["delay"], float(row["gamma"])) for row in rows} == {
        (d, g) for d in ("0", "1") for g in (0.9, 0.99)
    }
    # D = 0: policy iteration reaches the gamma-optimum; its success from plain value iteration
    mdp, goals = blackwell._corridor(2000)
    next_state = mdp.transitions.indices.reshape(mdp.n_states, mdp.n_actions)
    for gamma in (0.9, 0.99):
        values = optimal_values(next_state, mdp.rewards, gamma, sweeps=4000)
        policy = (mdp.rewards + gamma * values[next_state]).argmax(axis=1)
        states = np.arange(mdp.n_states)
        for _ in range(mdp.n_states):
            states = next_state[states, policy[states]]
        expected = np.isin(states, goals).mean()
        row = next(row for row in rows if row["delay"] == "0" and float(row["gamma"]) == gamma)
        # at gamma = 0.9 one cell is an exact tie (0.9 * gamma^a = gamma^(a+1)): one cell of slack
        assert float(row["success"]) == pytest.approx(expected, abs=1.01 / mdp.n_states)
    assert (tmp_path / "blackwell.png").stat().st_size > 0


def test_pointmaze_reach_distances_follow_the_corridors_and_summaries_pair_seeds():
    from sb3_delayed.experiments.pointmaze_reach import distance_bands, maze_distances, summarise

    u_map = [[1, 1, 1, 1, 1], [1, 0, 1, "g", 1], [1, "r", 0, 0, 1], [1, 1, 1, 1, 1]]
    distances = maze_distances(u_map)
    assert distances[(1, 1)][(1, 3)] == 4  # round the wall, where the straight line is 2 cells
    assert distances[(2, 1)][(2, 3)] == 2 and distances[(1, 3)][(1, 3)] == 0
    assert set(distances) == {(1, 1), (1, 3), (2, 1), (2, 2), (2, 3)}
    rows = [
        dict(arm="sac", seed=0, distance=4, success=1.0, first_at_goal=30, steps_at_goal=570),
        dict(arm="sac", seed=0, distance=4, success=0.0, first_at_goal=None, steps_at_goal=0),
        dict(arm="sac", seed=1, distance=4, success=1.0, first_at_goal=50, steps_at_goal=540),
        dict(arm="gsac", seed=0, distance=2, success=1.0, first_at_goal=10, steps_at_goal=590),
    ]
    by_arm = {(row["arm"], row["distance"]): row for row in summarise(rows)}
    sac = by_arm[("sac", 4)]
    assert (sac["seeds"], sac["episodes"], sac["success"], sac["first_at_goal"]) == (2, 3, 0.75, 40.0)
    assert sac["steps_at_goal"] == 370.0  # the mean over the episodes: (570 + 0 + 540) / 3
    assert 0.5 <= sac["success_low"] <= 0.75 <= sac["success_high"] <= 1.0
    assert by_arm[("gsac", 2)]["success"] == 1.0
    bands = summarise(distance_bands(rows, [3]))
    assert [(row["arm"], row["distance"], row["episodes"]) for row in bands] == [
        ("sac", "4", 3), ("sac", "all", 3), ("gsac", "1-3", 1), ("gsac", "all", 1)
    ]  # fmt: skip
