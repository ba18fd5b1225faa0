import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the ids)
from sb3_delayed.envs.point_maze import (  # noqa: E402
    S_MAZE,
    U_MAZE,
    DeceptivePointMazeEnv,
    SMazeEnv,
    UMazeEnv,
    maze_distances,
)

MAZE_IDS = ["sb3_delayed/SMaze-v0", "sb3_delayed/UMaze-v0"]
GAMMA = 0.99


def drive(env: gym.Env, cell: tuple[int, int], goal: str, max_steps: int = 200) -> tuple[int, float, str]:
    """Run the scripted controller from ``cell``: (arrival step at a goal, return, goal reached)."""
    obs, _ = env.reset(options={"reset_cell": cell})
    total, arrival, reached = 0.0, max_steps, None
    for step in range(1, max_steps + 1):
        obs, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, goal))
        total += reward
        if info["goal"] is not None and reached is None:
            arrival, reached = step, info["goal"]
        assert not terminated  # goals are absorbing, never terminal
        if truncated:
            break
    return arrival, total, reached


@pytest.mark.parametrize("env_class", [SMazeEnv, UMazeEnv])
def test_check_env_and_spaces(env_class):
    env = env_class()
    check_env(env, warn=True)
    assert env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert env.observation_space.shape == (4,)
    assert env.observation_space.dtype == np.float32
    assert len(env.start_cells()) == 14


def test_registered_time_limit():
    env = gym.make("sb3_delayed/UMaze-v0")
    assert env.spec.max_episode_steps == 100
    env.reset(seed=0, options={"reset_cell": (4, 5)})
    for step in range(1, 101):
        # pushing into the corridor's side wall never reaches a goal
        _, reward, terminated, truncated, _ = env.step(np.array([1.0, 0.0]))
        assert reward == 0.0 and not terminated
        assert truncated == (step == 100)


@pytest.mark.parametrize("env_class, maze_map", [(SMazeEnv, S_MAZE), (UMazeEnv, U_MAZE)])
def test_every_start_cell_can_be_reset_to(env_class, maze_map):
    env = env_class()
    free = {(r, c) for r, row in enumerate(maze_map) for c, v in enumerate(row) if v == 0}
    assert set(env.start_cells()) == free
    for seed, cell in enumerate(env.start_cells()):
        obs, info = env.reset(seed=seed, options={"reset_cell": cell})
        centre = env.maze.cell_rowcol_to_xy(np.array(cell))
        assert np.all(np.abs(obs[:2] - centre) <= 0.25 + 1e-6)
        assert tuple(env.maze.cell_xy_to_rowcol(obs[:2])) == cell
        np.testing.assert_array_equal(obs[2:], 0.0)
        assert info["reset_cell"] == cell
    with pytest.raises(ValueError, match="reset_cell"):
        env.reset(options={"reset_cell": (0, 0)})


def test_default_starts_spread_over_the_maze():
    env = UMazeEnv()
    seen = {env.reset(seed=seed)[1]["reset_cell"] for seed in range(300)}
    assert seen == set(env.start_cells())


@pytest.mark.parametrize("env_id", MAZE_IDS)
@pytest.mark.parametrize("goal, value", [("best", 1.0), ("deceptive", 0.8)])
def test_reaching_a_goal_pays_its_value_once_and_terminates(env_id, goal, value):
    env = gym.make(env_id)
    cell = env.unwrapped.goal_cells[goal]
    for seed in range(5):
        obs, _ = env.reset(seed=seed, options={"reset_cell": cell})
        rewards, observations, truncations = [], [], []
        for _ in range(30):
            obs, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, goal))
            rewards.append(reward)
            observations.append(obs)
            truncations.append(truncated)
            assert not terminated
            if truncated:
                break
        # paid once, on arrival; the next step holds the ball at the goal's centre, pays 0 and truncates
        assert rewards[-2:] == [pytest.approx(value), 0.0] and sum(rewards) == pytest.approx(value)
        assert truncations[-2:] == [False, True] and info["goal"] == goal
        held = np.concatenate([env.unwrapped.goal_positions[goal], [0.0, 0.0]]).astype(np.float32)
        np.testing.assert_array_equal(observations[-1], held)
        np.testing.assert_array_equal(observations[-2], held)


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_once_terminal_goal_payment_ends_the_episode_on_arrival(env_id):
    env = gym.make(env_id, goal_payment="once_terminal")
    cell = env.unwrapped.goal_cells["best"]
    obs, _ = env.reset(seed=0, options={"reset_cell": cell})
    rewards = []
    for _ in range(30):
        obs, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, "best"))
        rewards.append(reward)
        assert not truncated
        if terminated:
            break
    # the arrival pays the goal's value and terminates; no step before it pays anything
    assert (
        terminated and info["goal"] == "best" and rewards[-1] == pytest.approx(1.0) and sum(rewards[:-1]) == 0
    )


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_every_step_goal_payment_pays_while_held_until_the_time_limit(env_id):
    env = gym.make(env_id, goal_payment="every_step")
    assert env.spec.max_episode_steps == 100
    cell = env.unwrapped.goal_cells["deceptive"]
    obs, _ = env.reset(seed=0, options={"reset_cell": cell})
    rewards = []
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, "deceptive"))
        rewards.append(reward)
        assert not terminated
        if truncated:
            break
    arrival = next(i for i, r in enumerate(rewards) if r > 0)
    # the goal pays 0.8 on arrival and at every held step, until the 100-step limit truncates
    assert len(rewards) == 100 and info["goal"] == "deceptive"
    assert rewards[arrival:] == [pytest.approx(0.8)] * (100 - arrival) and sum(rewards[:arrival]) == 0.0


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_far_goal_reachable_and_deceptive_goal_preferred_near_it(env_id):
    """The design claim, measured with the scripted controller (an upper bound on the fastest times)."""
    env = gym.make(env_id)
    maze = env.unwrapped
    prefers_deceptive = []
    for cell in maze.start_cells():
        if cell in maze.goal_cells.values():
            continue
        t_best, return_best, end_best = drive(env, cell, "best")
        t_deceptive, return_deceptive, end_deceptive = drive(env, cell, "deceptive")
        # both goals are reached within the registered 100 steps from every non-goal cell
        assert (end_best, end_deceptive) == ("best", "deceptive")
        assert max(t_best, t_deceptive) <= env.spec.max_episode_steps
        # discounted value of each goal for a gamma agent: value * gamma^(arrival step - 1)
        prefers_deceptive.append(0.8 * GAMMA ** (t_deceptive - 1) > 1.0 * GAMMA ** (t_best - 1))
        # the preference follows the distance in cells: deceptive only where it is the nearer goal
        if prefers_deceptive[-1]:
            assert maze.goal_distances["deceptive"][cell] < maze.goal_distances["best"][cell]
    # a gamma = 0.99 agent prefers the deceptive goal from some cells, but not from most of them
    assert 2 <= sum(prefers_deceptive) <= len(prefers_deceptive) // 2


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_same_seed_same_trajectory(env_id):
    trajectories = []
    for _ in range(2):
        env = gym.make(env_id)
        env.action_space.seed(7)
        observations = [env.reset(seed=3)[0]]
        for _ in range(40):
            observations.append(env.step(env.action_space.sample())[0])
        trajectories.append(np.array(observations))
    np.testing.assert_array_equal(trajectories[0], trajectories[1])
    other = gym.make(env_id).reset(seed=4)[0]
    assert not np.array_equal(other, trajectories[0][0])


def test_render_shows_walls_goals_and_ball():
    env = gym.make("sb3_delayed/SMaze-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"reset_cell": (5, 3)})
    try:
        image = env.render()
    except Exception as error:  # no OpenGL back end on this machine
        pytest.skip(f"MuJoCo rendering unavailable: {error}")
    assert image.ndim == 3 and image.shape[2] == 3
    pixels = image.reshape(-1, 3).astype(int)
    red, green, blue = pixels[:, 0], pixels[:, 1], pixels[:, 2]
    assert np.any((green > 150) & (red < 100) & (blue < 100)), "no green (best goal) pixel"
    assert np.any((blue > 150) & (red < 100) & (green < 150)), "no blue (deceptive goal) pixel"
    assert np.any((red > 200) & (green > 80) & (green < 170) & (blue < 60)), "no orange (ball) pixel"


def test_maze_distances_is_breadth_first():
    distances = maze_distances(U_MAZE, (1, 1))
    assert distances[6, 1] == 13 and distances[1, 5] == 4 and distances[0, 0] == -1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"maze_map": [[1, 1, 1], [1, 1, 1], [1, 1, 1]]}, "no free cell"),
        ({"best_goal_cell": (0, 0)}, "wall"),
        ({"deceptive_goal_cell": (2, 2)}, "wall"),
        ({"best_goal_cell": (20, 1)}, "outside"),
        ({"deceptive_goal_cell": (1, 1)}, "differ"),
        ({"maze_map": [[1, 1, 1], [1, 0, 1, 1], [1, 1, 1]]}, "rectangular"),
        ({"maze_map": [[1, 1, 1], [1, 0, 0], [1, 1, 1]]}, "walled in"),
        ({"maze_map": [[1, 1, 1], [1, 2, 1], [1, 1, 1]]}, "0 \\(free\\) or 1"),
        ({"action_repeat": 0}, "action_repeat"),
        ({"goal_radius": 1.5}, "goal_radius"),
        ({"goal_payment": "twice"}, "goal_payment"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    arguments = {"maze_map": U_MAZE, "best_goal_cell": (1, 1), "deceptive_goal_cell": (6, 1), **kwargs}
    if arguments["maze_map"] is not U_MAZE:  # a malformed map is refused before its goals are looked at
        arguments.update(best_goal_cell=(1, 1), deceptive_goal_cell=(1, 1))
    with pytest.raises(ValueError, match=match):
        DeceptivePointMazeEnv(**arguments)


@pytest.mark.parametrize("env_id", ["sb3_delayed/UMaze-v0", "sb3_delayed/SMaze-v0"])
def test_restore_observation_puts_the_ball_in_that_state(env_id):
    env = gym.make(env_id, goal_payment="every_step").unwrapped
    env.reset(seed=0)
    moving = np.array([1.2, -0.3, 0.5, -0.25])
    assert np.allclose(env.restore_observation(moving), moving, atol=1e-6)
    assert env.absorbed_at is None
    obs, reward, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert not np.allclose(obs[:2], moving[:2]) and reward == 0.0 and info["goal"] is None
    # a ball at rest on a goal's centre is that goal's absorbing state: it keeps paying, nothing moves
    goal = env.goal_positions["deceptive"]
    held = env.restore_observation(np.array([goal[0], goal[1], 0.0, 0.0], dtype=np.float32))
    assert env.absorbed_at == "deceptive"
    obs, reward, _, _, info = env.step(np.ones(2, dtype=np.float32))
    assert reward == 0.8 and info["goal"] == "deceptive" and np.allclose(obs, held)
    with pytest.raises(ValueError, match="4 finite numbers"):
        env.restore_observation(np.array([0.0, 0.0, np.nan, 0.0]))
