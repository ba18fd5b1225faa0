"""``sb3-delayed demo`` (``make demo``): the exact maze demo, checked against independent computations.

The full demo with its learning runs (``--full``) is tested in ``tests/test_cli.py``.
"""

from __future__ import annotations

import csv
import inspect

import numpy as np
import pytest

from sb3_delayed.cli import main
from sb3_delayed.envs.grid_maze import GridUMazeEnv
from sb3_delayed.zoo.demo import demo_main
from sb3_delayed.zoo.maze_demo import GAMMA, GSAC_DELAY, MazeDemoResult, gsac_default_discount

#: long enough that every trajectory is absorbed and the weights after it are below 1e-15
HORIZON = 5000


def walk(env: GridUMazeEnv, policy: np.ndarray) -> np.ndarray:
    """The cell each start cell's deterministic trajectory ends in (goal cells are absorbing)."""
    cells = np.arange(env.n_states)
    for _ in range(env.n_states):
        cells = env.next_state[cells, policy[cells]]
    return cells


def action_values(env: GridUMazeEnv, policy: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``Q(s, a) = sum_t weights[t] r_t``: first ``a`` from ``s``, then ``policy``, by stepping the maze."""
    n_states, n_actions = env.next_state.shape
    states = np.repeat(np.arange(n_states), n_actions)
    q = weights[0] * env.cell_rewards[states]
    states = env.next_state[states, np.tile(np.arange(n_actions), n_states)]
    for weight in weights[1:]:
        q += weight * env.cell_rewards[states]
        states = env.next_state[states, policy[states]]
    return q.reshape(n_states, n_actions)


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> MazeDemoResult:
    result = demo_main(["-o", str(tmp_path_factory.mktemp("demo"))])
    assert isinstance(result, MazeDemoResult)
    return result


def test_counts_are_where_the_policies_walk(demo):
    env = GridUMazeEnv()
    starts = np.setdiff1d(np.arange(env.n_states), [env.best_state, env.deceptive_state])
    assert demo.maze == "umaze" and demo.n_start_cells == len(starts) == 73
    for solution in demo.solutions.values():
        end = walk(env, solution.policy)
        goal = np.where(end == env.deceptive_state, "deceptive", "neither")
        goal = np.where(end == env.best_state, "best", goal)
        np.testing.assert_array_equal(solution.goal, goal)
        assert solution.n_best == int((end[starts] == env.best_state).sum())
        assert solution.n_deceptive == int((end[starts] == env.deceptive_state).sum())
        assert solution.converged
    sac, gsac = demo.solutions["sac"], demo.solutions["gsac"]
    # the demo's message: the geometric discount settles for the deceptive goal, GSAC's criterion does not
    assert (sac.n_best, sac.n_deceptive) == (20, 53)
    assert (gsac.n_best, gsac.n_deceptive) == (73, 0)
    matched = demo.solutions["matched"]
    assert sac.n_best < matched.n_best < gsac.n_best
    assert sac.average_reward < matched.average_reward < gsac.average_reward <= 1.0


def test_each_policy_is_greedy_for_its_own_criterion(demo):
    """Independent of the solver: each policy's Q from stepped trajectories, and its action is a best one."""
    env = GridUMazeEnv()
    t = np.arange(HORIZON)
    gammas = {"sac": GAMMA, "matched": demo.solutions["matched"].discount.gammas[0]}
    for key, solution in demo.solutions.items():
        if key == "gsac":  # Phi_0 + 0.1 Phi_1 with equal gammas: gamma^t (1 + 0.1 (t + 1))
            weights = GAMMA**t * (1.0 + 0.1 * (t + 1))
        else:
            weights = gammas[key] ** t
        q = action_values(env, solution.policy, weights)
        chosen = q[np.arange(env.n_states), solution.policy]
        np.testing.assert_allclose(chosen, q.max(axis=1), rtol=1e-9, atol=1e-9)


def test_the_criteria_are_sacs_and_gsacs_defaults():
    from stable_baselines3 import SAC

    from sb3_delayed import GSAC

    gsac, sac = inspect.signature(GSAC).parameters, inspect.signature(SAC).parameters
    assert gsac["delay"].default == GSAC_DELAY and gsac["gamma"].default == GAMMA == sac["gamma"].default
    assert gsac["gammas"].default is None and gsac["delay_weights"].default is None
    discount = gsac_default_discount()
    np.testing.assert_array_equal(discount.gammas, [0.99, 0.99])
    np.testing.assert_array_equal(discount.weights, [1.0, 0.1])


def test_outputs_summary_and_the_same_figure_every_run(demo, tmp_path, capsys):
    folder = demo.figure.parent
    names = sorted(path.name for path in folder.iterdir())
    assert names == ["goals_umaze.csv", "goals_umaze.png", "summary.txt"]
    assert demo.figure.read_bytes()[:4] == b"\x89PNG"
    summary = demo.summary.read_text()
    assert summary.startswith(f"command: sb3-delayed demo -o {folder}\n")
    assert "SAC's criterion (gamma 0.99): best goal from 20, deceptive goal from 53" in summary
    gsac = "GSAC's criterion (Phi_0 + 0.1 Phi_1, gamma 0.99)"
    assert f"{gsac}: best goal from 73, deceptive goal from 0" in summary
    assert "wall time" in summary
    with open(demo.table, newline="") as handle:
        rows = list(csv.DictReader(handle))
    env = GridUMazeEnv()
    assert len(rows) == env.n_states
    for key, solution in demo.solutions.items():
        assert [row[f"{key}_goal"] for row in rows] == solution.goal.tolist()
        assert [int(row[f"{key}_action"]) for row in rows] == solution.policy.tolist()
    # the command line: same numbers printed, the same figure and table byte for byte
    assert main(["demo", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "SAC's criterion takes the deceptive goal from 53 of 73 start cells" in out
    assert "GSAC's takes the best goal from 73 of 73" in out and "Demo done in" in out
    assert (tmp_path / "goals_umaze.png").read_bytes() == demo.figure.read_bytes()
    assert (tmp_path / "goals_umaze.csv").read_bytes() == demo.table.read_bytes()


def test_other_maze(tmp_path):
    result = demo_main(["--maze", "tmaze", "-o", str(tmp_path)])
    assert result.figure.name == "goals_tmaze.png" and result.n_start_cells == 70
    assert result.solutions["gsac"].n_best > result.solutions["sac"].n_best


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-n", "100"], "--n-timesteps: only with --full"),
        (["--seed", "1", "--corridor-delay", "2"], "--seed, --corridor-delay: only with --full"),
        (["--full", "--maze", "tmaze"], "--maze: only without --full"),
        (["--maze", "nomaze"], "invalid choice"),
    ],
)
def test_options_refused_where_they_do_not_apply(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as error:
        demo_main([*argv, "-o", str(tmp_path)])
    assert error.value.code == 2 and message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
