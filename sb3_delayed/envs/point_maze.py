"""Continuous deceptive mazes: a force-actuated MuJoCo ball with a near deceptive goal and a far best goal.

The maze model (walls from a 0/1 map), the ball's physics and the cell <-> position conversions are
gymnasium-robotics' PointMaze (``Maze.make_maze``, ``PointEnv``); this module only adds the two goals,
the sparse reward, the flat observation and per-cell resets.

Design (the documentation page "Environments", section "Continuous mazes", has the measurements behind it):

- observation ``(x, y, vx, vy)`` (float32), action a 2-D force in ``[-1, 1]^2``;
- one environment step repeats the action for ``action_repeat`` physics steps of PointEnv (each
  0.01 s, speed clipped at 5 per axis as in PointMaze), so the ball crosses a cell in about
  4 steps at full speed instead of 20;
- reaching a goal (distance to its centre <= ``goal_radius`` after any physics step) pays the
  goal's value once; every other step pays 0 (no step penalty, no shaping);
- a reached goal is absorbing but does not *terminate*: the ball is held at the goal's centre
  (observation ``(goal_x, goal_y, 0, 0)``) and the next step, paying 0, truncates the episode. Ending
  with ``terminated`` would make SAC's entropy bonus, which a terminal state no longer collects, a
  reason to avoid the goals (measured: after 30k steps SAC's critic valued wandering at about 6, far
  above any goal, and reached none); an absorbing state keeps collecting it, so only the goal values
  differ between the two choices. One held step is enough for learners to fit that state's value;
- ``goal_payment="every_step"`` is the alternative of the tabular grid mazes (reward cells absorbing and
  paying at every step): the held goal pays its value at every step until the time limit truncates;
- a reset starts at a free cell's centre plus uniform noise of ``+-position_noise_range`` cells per
  axis (PointMaze's usual noise); by default the cell is uniform over all free cells.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from collections import deque
from collections.abc import Sequence
from typing import Any

# headless rendering: MuJoCo's EGL back end unless the user chose one (read when MuJoCo's renderer loads)
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


def _drop_adroit_notice() -> None:
    """gymnasium-robotics prints a notice about its Adroit environments' rewards (not used here) to stderr
    when imported (through ``farama_notifications``); this drops that one notice and no other."""
    try:
        from farama_notifications import notifications
    except ImportError:  # pragma: no cover - an older gymnasium-robotics without notifications
        return
    versions = notifications.get("gymnasium_robotics", {})
    for version, message in list(versions.items()):
        if message.startswith("AdroitHand"):
            del versions[version]


_drop_adroit_notice()

import gymnasium as gym  # noqa: E402
import gymnasium_robotics  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium.utils.ezpickle import EzPickle  # noqa: E402
from gymnasium_robotics.envs.maze.maze_v4 import Maze  # noqa: E402
from gymnasium_robotics.envs.maze.point import PointEnv  # noqa: E402

# S-maze (12 x 7): column 5 rows 1-4, row 5 columns 1-5, column 1 rows 6-10 (14 free cells)
S_MAZE = [
    [1, 1, 1, 1, 1, 1, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 0, 1, 1, 1, 1, 1],
    [1, 1, 1, 1, 1, 1, 1],
]
S_MAZE_BEST_GOAL = (1, 5)
S_MAZE_DECEPTIVE_GOAL = (10, 1)

# U-maze (8 x 7): row 1 columns 1-5, column 5 rows 2-5, row 6 columns 1-5 (14 free cells)
U_MAZE = [
    [1, 1, 1, 1, 1, 1, 1],
    [1, 0, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 1, 1, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1],
]
U_MAZE_BEST_GOAL = (1, 1)
U_MAZE_DECEPTIVE_GOAL = (6, 1)

# gymnasium-robotics' PointMaze geometry: unit cells, walls 0.4 high
_CELL_SIZE = 1.0
_WALL_HEIGHT = 0.4
_POINT_XML = os.path.join(
    os.path.dirname(gymnasium_robotics.__file__), "envs", "assets", "point", "point.xml"
)

BEST_RGBA = "0.1 0.8 0.1 0.6"  # green
DECEPTIVE_RGBA = "0.1 0.3 0.9 0.6"  # blue
BALL_RGBA = "1.0 0.5 0.0 1.0"  # orange


def _validate_maze(
    maze_map: Sequence[Sequence[int]], goal_cells: dict[str, tuple[int, int]]
) -> list[list[int]]:
    """Return ``maze_map`` as a list of lists of 0/1, raising ``ValueError`` on a malformed map or goal."""
    rows = [list(row) for row in maze_map]
    if len(rows) == 0 or len(rows[0]) == 0:
        raise ValueError("maze_map must be a non-empty list of rows")
    if any(len(row) != len(rows[0]) for row in rows):
        raise ValueError("maze_map must be rectangular (all rows of the same length)")
    if any(cell not in (0, 1) for row in rows for cell in row):
        raise ValueError("maze_map cells must be 0 (free) or 1 (wall)")
    if not any(cell == 0 for row in rows for cell in row):
        raise ValueError("maze_map has no free cell")
    for row, cells in enumerate(rows):
        for col, cell in enumerate(cells):
            if cell == 0 and (row in (0, len(rows) - 1) or col in (0, len(cells) - 1)):
                raise ValueError(f"maze_map must be walled in: free cell {(row, col)} lies on the border")
    for name, (row, col) in goal_cells.items():
        if not (0 <= row < len(rows) and 0 <= col < len(rows[0])):
            raise ValueError(f"{name}={(row, col)} lies outside the {len(rows)}x{len(rows[0])} maze_map")
        if rows[row][col] != 0:
            raise ValueError(f"{name}={(row, col)} is a wall cell of maze_map")
    if len(set(goal_cells.values())) != len(goal_cells):
        raise ValueError(f"best_goal_cell and deceptive_goal_cell must differ, got {goal_cells}")
    return rows


def maze_distances(maze_map: Sequence[Sequence[int]], cell: tuple[int, int]) -> np.ndarray:
    """Breadth-first distance in cells (4-neighbourhood) from ``cell`` to each cell, ``-1`` if unreachable."""
    distances = -np.ones((len(maze_map), len(maze_map[0])), dtype=int)
    distances[cell] = 0
    queue = deque([cell])
    while queue:
        row, col = queue.popleft()
        for d_row, d_col in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nxt = (row + d_row, col + d_col)
            if maze_map[nxt[0]][nxt[1]] == 0 and distances[nxt] < 0:
                distances[nxt] = distances[row, col] + 1
                queue.append(nxt)
    return distances


#: How a reached goal pays: once on arrival (then truncation), once on arrival ending the episode
#: (termination: success ends the episode), or at every step while it holds the ball.
GOAL_PAYMENTS = ("once", "once_terminal", "every_step")


class DeceptivePointMazeEnv(gym.Env, EzPickle):
    """
    A MuJoCo ball in a maze with two absorbing goals: the best one and a deceptive one of lower value.

    :param maze_map: rows of 0 (free) / 1 (wall); the outer border must be walls
    :param best_goal_cell: ``(row, col)`` of the best goal
    :param deceptive_goal_cell: ``(row, col)`` of the deceptive goal
    :param best_reward: value paid on reaching the best goal
    :param deceptive_reward: value paid on reaching the deceptive goal
    :param goal_radius: a goal is reached within this distance of its cell centre (cells are 1 wide)
    :param action_repeat: physics steps of PointEnv (0.01 s each) per environment step
    :param position_noise_range: reset noise, uniform in ``+-position_noise_range`` cells per axis
    :param goal_payment: ``"once"`` (default): a goal pays its value on arrival, the held ball's next step
        pays 0 and truncates the episode; ``"once_terminal"``: a goal pays its value on arrival and the
        episode terminates there (the common sparse task: success ends the episode, so learners do not
        bootstrap from the goal); ``"every_step"``: the held goal pays its value at every step,
        until the time limit ends the episode (as the absorbing reward cells of the grid mazes)
    :param render_mode: ``None`` or ``"rgb_array"`` (top view of walls, both goals and the ball)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        maze_map: Sequence[Sequence[int]],
        best_goal_cell: tuple[int, int],
        deceptive_goal_cell: tuple[int, int],
        best_reward: float = 1.0,
        deceptive_reward: float = 0.8,
        goal_radius: float = 0.25,
        action_repeat: int = 4,
        position_noise_range: float = 0.25,
        goal_payment: str = "once",
        render_mode: str | None = None,
    ) -> None:
        EzPickle.__init__(
            self,
            maze_map=maze_map,
            best_goal_cell=best_goal_cell,
            deceptive_goal_cell=deceptive_goal_cell,
            best_reward=best_reward,
            deceptive_reward=deceptive_reward,
            goal_radius=goal_radius,
            action_repeat=action_repeat,
            position_noise_range=position_noise_range,
            goal_payment=goal_payment,
            render_mode=render_mode,
        )
        best_goal_cell, deceptive_goal_cell = tuple(best_goal_cell), tuple(deceptive_goal_cell)
        self.maze_map = _validate_maze(
            maze_map, {"best_goal_cell": best_goal_cell, "deceptive_goal_cell": deceptive_goal_cell}
        )
        if action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {action_repeat}")
        if not 0.0 < goal_radius < _CELL_SIZE:
            raise ValueError(f"goal_radius must be in (0, 1) (cells are 1 wide), got {goal_radius}")
        if not 0.0 <= position_noise_range < 0.5:
            raise ValueError(f"position_noise_range must be in [0, 0.5), got {position_noise_range}")
        if goal_payment not in GOAL_PAYMENTS:
            raise ValueError(f"goal_payment must be one of {GOAL_PAYMENTS}, got {goal_payment!r}")
        self.goal_payment = goal_payment
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode}"
            )
        self.goal_cells = {"best": best_goal_cell, "deceptive": deceptive_goal_cell}
        self.goal_rewards = {"best": float(best_reward), "deceptive": float(deceptive_reward)}
        self.goal_radius = float(goal_radius)
        self.action_repeat = int(action_repeat)
        self.position_noise_range = float(position_noise_range)
        self.render_mode = render_mode

        self.maze, self.point_env = self._build_simulation(render_mode)
        self.goal_positions = {
            name: self.maze.cell_rowcol_to_xy(np.array(cell)) for name, cell in self.goal_cells.items()
        }
        self._start_cells = [
            (row, col)
            for row, cells in enumerate(self.maze_map)
            for col, cell in enumerate(cells)
            if cell == 0
        ]
        self.goal_distances = {
            name: maze_distances(self.maze_map, cell) for name, cell in self.goal_cells.items()
        }

        self.absorbed_at: str | None = None  # the goal holding the ball, once reached
        self.action_space = self.point_env.action_space
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)

    def _build_simulation(self, render_mode: str | None) -> tuple[Maze, PointEnv]:
        """PointMaze's model generation on a copy of its ball model extended with the two goal markers."""
        tree = ET.parse(_POINT_XML)
        worldbody = tree.find(".//worldbody")
        tree.find(".//site[@name='particle_site']").set("rgba", BALL_RGBA)
        for name, rgba in (("best", BEST_RGBA), ("deceptive", DECEPTIVE_RGBA)):
            row, col = self.goal_cells[name]
            n_rows, n_cols = len(self.maze_map), len(self.maze_map[0])
            x = (col + 0.5) * _CELL_SIZE - n_cols / 2 * _CELL_SIZE
            y = n_rows / 2 * _CELL_SIZE - (row + 0.5) * _CELL_SIZE
            ET.SubElement(
                worldbody,
                "site",
                name=f"{name}_goal",
                pos=f"{x} {y} 0.0",
                size=f"{self.goal_radius} 0.01",
                rgba=rgba,
                type="cylinder",
            )
        with tempfile.NamedTemporaryFile("wb", suffix=".xml", delete=False) as agent_file:
            tree.write(agent_file)
        try:
            maze, model_path = Maze.make_maze(agent_file.name, self.maze_map, _CELL_SIZE, _WALL_HEIGHT)
        finally:
            os.remove(agent_file.name)
        try:
            camera = {
                "distance": 1.6 * max(len(self.maze_map), len(self.maze_map[0])),
                "elevation": -90.0,
                "azimuth": 90.0,
                "lookat": np.zeros(3),
            }
            point_env = PointEnv(
                xml_file=model_path,
                render_mode=render_mode,
                default_camera_config=camera,
                width=320,
                height=320,
            )
        finally:
            os.remove(model_path)
        # PointMaze's own (single, red) target marker is not used here
        point_env.model.site_rgba[point_env.model.site("target").id] = 0.0
        return maze, point_env

    def start_cells(self) -> list[tuple[int, int]]:
        """The free cells ``(row, col)`` of the maze, in row-major order (goal cells included)."""
        return list(self._start_cells)

    def expert_action(self, observation: np.ndarray, goal: str = "best") -> np.ndarray:
        """
        A scripted controller (for tests and measurements): full speed along the shortest path to ``goal``.

        It steers the velocity towards the centre of the next cell of the path (the goal's centre once in
        the goal cell), at most 5 per axis, and saturates the force; it is fast, not optimal.

        :param observation: ``(x, y, vx, vy)``
        :param goal: ``"best"`` or ``"deceptive"``
        :return: the action in ``[-1, 1]^2``
        """
        if goal not in self.goal_cells:
            raise ValueError(f"goal must be one of {sorted(self.goal_cells)}, got {goal!r}")
        position, velocity = (
            np.asarray(observation[:2], dtype=float),
            np.asarray(observation[2:4], dtype=float),
        )
        distances = self.goal_distances[goal]
        here = tuple(int(v) for v in self.maze.cell_xy_to_rowcol(position))
        if distances[here] <= 0:  # in the goal cell (or, after a numerical glitch, outside the free cells)
            waypoint = self.goal_positions[goal]
        else:
            neighbours = [(here[0] + dr, here[1] + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            nearer = min((n for n in neighbours if distances[n] >= 0), key=lambda n: distances[n])
            waypoint = self.maze.cell_rowcol_to_xy(np.array(nearer))
        desired_velocity = np.clip(10.0 * (waypoint - position), -5.0, 5.0)
        return np.clip(2.0 * (desired_velocity - velocity), -1.0, 1.0).astype(np.float32)

    def _observation(self) -> np.ndarray:
        return np.concatenate([self.point_env.data.qpos, self.point_env.data.qvel]).astype(np.float32)

    def _reached_goal(self) -> str | None:
        position = self.point_env.data.qpos[:2]
        for name, goal_position in self.goal_positions.items():
            if np.linalg.norm(position - goal_position) <= self.goal_radius:
                return name
        return None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """
        Start the ball at rest near a cell centre.

        :param seed: seed of the environment's random generator
        :param options: ``{"reset_cell": (row, col)}`` starts in that free cell; otherwise a uniform free cell
        """
        super().reset(seed=seed)
        cell = None if options is None else options.get("reset_cell")
        if cell is None:
            cell = self._start_cells[self.np_random.integers(len(self._start_cells))]
        cell = (int(cell[0]), int(cell[1]))
        if cell not in self._start_cells:
            raise ValueError(f"reset_cell={cell} is not a free cell of the maze")
        noise = (
            self.np_random.uniform(-self.position_noise_range, self.position_noise_range, size=2) * _CELL_SIZE
        )
        self.point_env.set_state(self.maze.cell_rowcol_to_xy(np.array(cell)) + noise, np.zeros(2))
        self.reset_cell = cell
        self.absorbed_at = None
        return self._observation(), {"reset_cell": cell}

    def restore_observation(self, observation: np.ndarray) -> np.ndarray:
        """
        Put the ball in the state an observation describes (after ``reset``), e.g. a replay-buffer state.

        The observation ``(x, y, vx, vy)`` is the whole state: a ball at rest on a goal's centre is that
        goal's absorbing state. Returns the observation of the restored state.

        :param observation: ``(x, y, vx, vy)``
        """
        observation = np.asarray(observation, dtype=float)
        if observation.shape != (4,) or not np.all(np.isfinite(observation)):
            raise ValueError(f"observation must be 4 finite numbers (x, y, vx, vy), got {observation}")
        position, velocity = observation[:2], observation[2:]
        self.absorbed_at = None
        if not np.any(velocity):
            for name, goal_position in self.goal_positions.items():
                if np.allclose(position, goal_position, atol=1e-5):
                    self.absorbed_at = name
        self.point_env.set_state(position, velocity)
        return self._observation()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.absorbed_at is not None:
            if self.goal_payment == "every_step":
                # the absorbing goal keeps paying; the time limit ends the episode
                reward = self.goal_rewards[self.absorbed_at]
                return self._observation(), reward, False, False, {"goal": self.absorbed_at}
            # the absorbing goal state: nothing moves, nothing is paid; the episode is cut here (truncated,
            # so learners bootstrap from this state, whose value is that of staying in it)
            return self._observation(), 0.0, False, True, {"goal": self.absorbed_at}
        reached = None
        for _ in range(self.action_repeat):
            self.point_env.step(action)  # clips the action to [-1, 1] and the speed to 5 per axis
            reached = self._reached_goal()
            if reached is not None:
                break
        reward = 0.0
        if reached is not None:
            # sparse reward: the goal's value once, on arrival; the ball is then held at the goal's centre
            reward = self.goal_rewards[reached]
            self.absorbed_at = reached
            self.point_env.set_state(self.goal_positions[reached], np.zeros(2))
        terminated = reached is not None and self.goal_payment == "once_terminal"
        return self._observation(), reward, terminated, False, {"goal": reached}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        return self.point_env.render()

    def close(self) -> None:
        self.point_env.close()


class SMazeEnv(DeceptivePointMazeEnv):
    """S-shaped corridor of 14 cells: best goal (+1.0) at the top end, deceptive (+0.8) at the bottom end."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("maze_map", S_MAZE)
        kwargs.setdefault("best_goal_cell", S_MAZE_BEST_GOAL)
        kwargs.setdefault("deceptive_goal_cell", S_MAZE_DECEPTIVE_GOAL)
        super().__init__(**kwargs)


class UMazeEnv(DeceptivePointMazeEnv):
    """U-shaped corridor of 14 cells: best goal (+1.0) ends the top arm, deceptive (+0.8) the bottom arm."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("maze_map", U_MAZE)
        kwargs.setdefault("best_goal_cell", U_MAZE_BEST_GOAL)
        kwargs.setdefault("deceptive_goal_cell", U_MAZE_DECEPTIVE_GOAL)
        super().__init__(**kwargs)
