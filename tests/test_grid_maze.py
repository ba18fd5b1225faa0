"""Grid mazes: gymnasium API, agreement with to_mdp(), random maze properties, design of the rewards."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sp
from gymnasium.utils.env_checker import check_env
from scipy.sparse.csgraph import connected_components

import sb3_delayed  # noqa: F401  (registers the ids)
from sb3_delayed.envs.grid_maze import (
    T_MAZE_LAYOUT,
    U_MAZE_LAYOUT,
    GridMazeEnv,
    GridRandomMazeEnv,
    GridTMazeEnv,
    GridUMazeEnv,
    random_maze_layout,
)

MAZE_IDS = ["sb3_delayed/GridUMaze-v0", "sb3_delayed/GridTMaze-v0", "sb3_delayed/GridRandomMaze-v0"]
MAZE_CLASSES = [GridUMazeEnv, GridTMazeEnv, GridRandomMazeEnv]


def free_cell_labels(free: np.ndarray) -> np.ndarray:
    """4-connected component label of every free cell (-1 on walls), from the mask alone."""
    index = -np.ones(free.shape, dtype=int)
    index[free] = np.arange(free.sum())
    rows, cols = [], []
    for d_row, d_col in ((0, 1), (1, 0)):
        both = free[: free.shape[0] - d_row, : free.shape[1] - d_col] & free[d_row:, d_col:]
        rows.append(index[: free.shape[0] - d_row, : free.shape[1] - d_col][both])
        cols.append(index[d_row:, d_col:][both])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(free.sum(), free.sum()))
    labels = -np.ones(free.shape, dtype=int)
    labels[free] = connected_components(graph, directed=False)[1]
    return labels


def free_cell_components(free: np.ndarray) -> int:
    return len(np.unique(free_cell_labels(free)[free]))


def geometric_greedy_policy(env: GridMazeEnv, gamma: float, sweeps: int = 4000) -> np.ndarray:
    """gamma-optimal greedy policy by plain value iteration (independent of the package's solvers)."""
    values = np.zeros(env.n_states)
    for _ in range(sweeps):
        values = (env.cell_rewards[:, None] + gamma * values[env.next_state]).max(axis=1)
    q = env.cell_rewards[:, None] + gamma * values[env.next_state]
    return q.argmax(axis=1)


def final_states(env: GridMazeEnv, policy: np.ndarray, steps: int = 1000) -> np.ndarray:
    states = np.arange(env.n_states)
    for _ in range(steps):
        states = env.next_state[states, policy[states]]
    return states


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_check_env_and_render(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 4000
    maze = env.unwrapped
    assert isinstance(maze.observation_space, gym.spaces.Discrete)
    assert maze.action_space.n == 4
    env.reset(seed=1)
    plain = env.render()
    assert plain.dtype == np.uint8 and plain.ndim == 3 and plain.shape[2] == 3
    maze.set_overlay(policy=np.zeros(maze.n_states, dtype=int), values=np.arange(maze.n_states, dtype=float))
    drawn = env.render()
    assert drawn.shape == plain.shape and np.any(drawn != plain)
    with pytest.raises(ValueError, match="policy"):
        maze.set_overlay(policy=np.zeros(maze.n_states + 1, dtype=int))


@pytest.mark.parametrize("env_class", MAZE_CLASSES)
def test_step_agrees_with_to_mdp(env_class):
    env = env_class()
    mdp = env.to_mdp()
    assert mdp.n_states == env.n_states and mdp.n_actions == 4
    np.testing.assert_allclose(mdp.initial, np.full(env.n_states, 1.0 / env.n_states))
    transitions = mdp.transitions.toarray().reshape(env.n_states, 4, env.n_states)
    rng = np.random.default_rng(0)
    for state, action in zip(rng.integers(env.n_states, size=300), rng.integers(4, size=300), strict=True):
        obs, info = env.reset(options={"state": int(state)})
        assert obs == state
        next_obs, reward, terminated, truncated, info = env.step(int(action))
        assert not terminated and not truncated
        assert transitions[state, action, next_obs] == 1.0 and transitions[state, action].sum() == 1.0
        assert reward == mdp.rewards[state, action]
        # the move itself, from the layout: one cell in the action's direction unless blocked or absorbing
        row, col = env.cells[state]
        target = (row + (-1, 0, 1, 0)[action], col + (0, 1, 0, -1)[action])
        absorbing = state in (env.best_state, env.deceptive_state)
        expected = (row, col) if absorbing or not env.free_mask[target] else target
        assert tuple(env.cells[next_obs]) == tuple(expected)
        assert info["cell"] == tuple(expected)


def test_rewards_from_layout():
    env = GridUMazeEnv()
    for row, line in enumerate(U_MAZE_LAYOUT):
        for col, char in enumerate(line):
            if char == "#":
                continue
            expected = {"G": 1.0, "B": 0.9, "R": -1.0}.get(char, 0.0)
            assert env.cell_rewards[env.state_index[row, col]] == expected
    assert len(env.penalty_cells) == sum(line.count("R") for line in U_MAZE_LAYOUT)
    # absorbing reward cells pay every step
    env.reset(options={"state": env.best_state})
    assert [env.step(a)[1] for a in range(4)] == [1.0] * 4
    assert env.state == env.best_state


def test_random_maze_reproducible_and_connected():
    for seed in range(4):
        first, second = random_maze_layout(maze_seed=seed), random_maze_layout(maze_seed=seed)
        assert first == second
        env = GridRandomMazeEnv(maze_seed=seed)
        assert free_cell_components(env.free_mask) == 1
        assert sum(line.count("G") for line in first) == 1 and sum(line.count("B") for line in first) == 1
    layouts = {tuple(random_maze_layout(maze_seed=seed)) for seed in range(4)}
    assert len(layouts) == 4
    np.testing.assert_array_equal(GridRandomMazeEnv().free_mask, GridRandomMazeEnv(maze_seed=3).free_mask)
    small = GridRandomMazeEnv(maze_seed=7, height=9, width=11, loop_fraction=0.0)
    assert small.free_mask.shape == (9, 11) and free_cell_components(small.free_mask) == 1


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="wall"):
        GridUMazeEnv(best_cell=(0, 0))
    with pytest.raises(ValueError, match="penalty_cells"):
        GridUMazeEnv(penalty_cells=[(4, 3)])
    with pytest.raises(ValueError, match="unreachable"):
        GridMazeEnv(["#######", "#G.#..#", "#..#.B#", "#######"])
    with pytest.raises(ValueError, match="unreachable"):  # cut off behind the absorbing deceptive cell
        GridMazeEnv(["#######", "#G.B..#", "#######"])
    with pytest.raises(ValueError, match="differ"):
        GridUMazeEnv(deceptive_cell=(5, 1))
    with pytest.raises(ValueError, match="best_cell"):
        GridMazeEnv(["#####", "#..B#", "#####"])
    with pytest.raises(ValueError, match="character"):
        GridMazeEnv(["#####", "#GxB#", "#####"])
    with pytest.raises(ValueError, match="render_mode"):
        GridUMazeEnv(render_mode="human")
    with pytest.raises(ValueError, match="odd"):
        random_maze_layout(height=10)
    with pytest.raises(ValueError, match="state"):
        GridTMazeEnv().reset(options={"state": 10_000})
    layout_cells = sum(ch != "#" for line in T_MAZE_LAYOUT for ch in line)
    assert GridTMazeEnv().n_states == layout_cells


@pytest.mark.parametrize("env_class", MAZE_CLASSES)
def test_design_geometric_deceived_average_reward_not(env_class):
    """gamma = 0.99 takes the deceptive cell from a large share of cells; the 4000-step optimum never does."""
    env = env_class()
    moving = np.ones(env.n_states, dtype=bool)
    moving[[env.best_state, env.deceptive_state]] = False
    ends = final_states(env, geometric_greedy_policy(env, 0.99))
    assert np.all(np.isin(ends, [env.best_state, env.deceptive_state]))
    assert np.mean(ends[moving] == env.deceptive_state) >= 0.4
    # the penalty really lies on the way: almost no cell reaches the best cell without crossing it
    clear = env.free_mask.copy()
    for cell in env.penalty_cells:
        clear[cell] = False
    labels = free_cell_labels(clear)
    assert np.mean(labels[clear] == labels[env.best_cell]) < 0.1

    # finite-horizon optimum of the total reward over 4000 steps, by backward induction
    horizon = 4000
    values = np.zeros(env.n_states)
    plan = np.empty((horizon, env.n_states), dtype=int)
    for t in range(horizon - 1, -1, -1):
        q = env.cell_rewards[:, None] + values[env.next_state]
        plan[t] = q.argmax(axis=1)
        values = q.max(axis=1)
    states = np.arange(env.n_states)
    for t in range(horizon // 2):
        states = env.next_state[states, plan[t, states]]
    assert np.all(states[moving] == env.best_state)
