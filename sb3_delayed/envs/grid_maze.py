"""Hard-exploration grid mazes: deterministic 4-neighbour moves, sparse deceptive rewards.

Three kinds of reward cell, each paying its reward on every step the agent spends in it:

- best (``+1``, green) and deceptive (``+0.9``, blue): absorbing, every action stays put;
- penalty (``-1``, red): ordinary cells, a corridor or patch the agent must cross on its way to the
  best cell.

A move into a wall (or off the grid) stays put. The observation is the index of the free cell
(row-major order), the action one of up, right, down, left. Reward cells are absorbing rather than
terminal, so an episode only ends by truncation (``max_episode_steps = 4000`` in the registry) and
``to_mdp()`` describes the same process as stepping the environment.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_delayed.envs.grid_geometry import ACTION_NAMES, MOVES, Cell
from sb3_delayed.envs.rendering import maze_rgb_array
from sb3_delayed.tabular.mdp import TabularMDP

__all__ = [
    "ACTION_NAMES",
    "MOVES",
    "Cell",
    "GridMazeEnv",
    "GridRandomMazeEnv",
    "GridTMazeEnv",
    "GridUMazeEnv",
    "T_MAZE_LAYOUT",
    "U_MAZE_LAYOUT",
    "random_maze_layout",
]

# '#' wall, '.' free, 'G' best, 'B' deceptive, 'R' penalty
U_MAZE_LAYOUT: tuple[str, ...] = (
    "####################",
    "#B.................#",
    "#..................#",
    "#..................#",
    "################...#",
    "#G..RRRRRRRRRR.....#",
    "####################",
)

T_MAZE_LAYOUT: tuple[str, ...] = (
    "###############################",
    "#B.....................RRRRRRG#",
    "#......................RRRRRR##",
    "#######...#####################",
    "#######...#####################",
    "#######...#####################",
    "#######...#####################",
    "#######...#####################",
    "###############################",
)


def _parse_layout(layout: Sequence[str]) -> tuple[np.ndarray, list[Cell], list[Cell], list[Cell]]:
    """Split a character layout into a free-cell mask and the cells marked G, B and R."""
    if len(layout) == 0:
        raise ValueError("layout must hold at least one row")
    width = max(len(row) for row in layout)
    free = np.zeros((len(layout), width), dtype=bool)
    marks: dict[str, list[Cell]] = {"G": [], "B": [], "R": []}
    for row, line in enumerate(layout):
        for col, char in enumerate(line):
            if char not in "#.GBR ":
                raise ValueError(f"layout: unknown character {char!r} at (row {row}, col {col})")
            free[row, col] = char != "#"
            if char in marks:
                marks[char].append((row, col))
    return free, marks["G"], marks["B"], marks["R"]


def _distances_from(free: np.ndarray, source: Cell) -> np.ndarray:
    """Breadth-first shortest-path lengths from ``source`` to every cell (-1 where unreachable)."""
    distance = np.full(free.shape, -1, dtype=np.int64)
    distance[source] = 0
    queue = deque([source])
    while queue:
        row, col = queue.popleft()
        for d_row, d_col in MOVES:
            nxt = (row + int(d_row), col + int(d_col))
            inside = 0 <= nxt[0] < free.shape[0] and 0 <= nxt[1] < free.shape[1]
            if inside and free[nxt] and distance[nxt] < 0:
                distance[nxt] = distance[row, col] + 1
                queue.append(nxt)
    return distance


class GridMazeEnv(gym.Env):
    """A grid maze with one best (+1), one deceptive (+0.9) cell and penalty (-1) cells.

    :param layout: rows of characters: ``#`` wall, ``.`` free, ``G`` best, ``B`` deceptive,
        ``R`` penalty. The keyword cell arguments below override the letters.
    :param best_cell: (row, col) of the absorbing best cell.
    :param deceptive_cell: (row, col) of the absorbing deceptive cell.
    :param penalty_cells: (row, col) of every penalty cell.
    :param best_reward: reward per step in the best cell.
    :param deceptive_reward: reward per step in the deceptive cell.
    :param penalty_reward: reward per step in a penalty cell.
    :param render_mode: ``None`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(
        self,
        layout: Sequence[str],
        best_cell: Cell | None = None,
        deceptive_cell: Cell | None = None,
        penalty_cells: Sequence[Cell] | None = None,
        best_reward: float = 1.0,
        deceptive_reward: float = 0.9,
        penalty_reward: float = -1.0,
        render_mode: str | None = None,
    ):
        free, best_marks, deceptive_marks, penalty_marks = _parse_layout(layout)
        self.free_mask: np.ndarray = free
        best = self._single_cell("best_cell", best_cell, best_marks)
        deceptive = self._single_cell("deceptive_cell", deceptive_cell, deceptive_marks)
        penalties = (
            [self._check_cell("penalty_cells", tuple(cell)) for cell in penalty_cells]
            if (penalty_cells is not None)
            else penalty_marks
        )
        if best == deceptive:
            raise ValueError(f"best_cell and deceptive_cell must differ, both are {best}")
        overlap = {best, deceptive} & set(penalties)
        if overlap:
            raise ValueError(f"penalty_cells must not contain the best or deceptive cell: {sorted(overlap)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        # the deceptive cell is absorbing: nothing may pass through it on the way to the best cell
        passable = free.copy()
        passable[deceptive] = False
        unreachable = passable & (_distances_from(passable, best) < 0)
        if unreachable.any():
            first = tuple(int(v) for v in np.argwhere(unreachable)[0])
            raise ValueError(
                f"best_cell {best} is unreachable from free cell {first} (cut off by walls or by the "
                "absorbing deceptive cell): every free cell must reach the best cell"
            )

        self.best_cell: Cell = best
        self.deceptive_cell: Cell = deceptive
        self.penalty_cells: list[Cell] = sorted(set(penalties))
        self.render_mode = render_mode

        # free cells in row-major order: state index <-> (row, col)
        self.cells: np.ndarray = np.argwhere(free)
        self.state_index: np.ndarray = np.full(free.shape, -1, dtype=np.int64)
        self.state_index[free] = np.arange(len(self.cells))
        n_states = len(self.cells)

        self.cell_rewards: np.ndarray = np.zeros(n_states)
        for cell in self.penalty_cells:
            self.cell_rewards[self.state_index[cell]] = penalty_reward
        self.cell_rewards[self.state_index[best]] = best_reward
        self.cell_rewards[self.state_index[deceptive]] = deceptive_reward
        self.best_state: int = int(self.state_index[best])
        self.deceptive_state: int = int(self.state_index[deceptive])
        self.penalty_states: np.ndarray = np.array(
            [self.state_index[cell] for cell in self.penalty_cells], dtype=np.int64
        )

        # next_state[s, a]: deterministic successor, reward cells absorbing
        self.next_state: np.ndarray = np.empty((n_states, len(MOVES)), dtype=np.int64)
        for state, (row, col) in enumerate(self.cells):
            for action, (d_row, d_col) in enumerate(MOVES):
                nxt_row, nxt_col = row + d_row, col + d_col
                inside = 0 <= nxt_row < free.shape[0] and 0 <= nxt_col < free.shape[1]
                self.next_state[state, action] = (
                    self.state_index[nxt_row, nxt_col] if inside and free[nxt_row, nxt_col] else state
                )
        self.next_state[[self.best_state, self.deceptive_state]] = np.array(
            [[self.best_state], [self.deceptive_state]]
        )

        self.observation_space = spaces.Discrete(n_states)
        self.action_space = spaces.Discrete(len(MOVES))
        self.state: int = 0
        self._overlay: dict[str, Any] = {"policy": None, "values": None}

    # ------------------------------------------------------------------ validation helpers
    def _check_cell(self, name: str, cell: Sequence[int]) -> Cell:
        if len(cell) != 2:
            raise ValueError(f"{name}: a cell is a (row, col) pair, got {cell!r}")
        row, col = int(cell[0]), int(cell[1])
        if not (0 <= row < self.free_mask.shape[0] and 0 <= col < self.free_mask.shape[1]):
            raise ValueError(f"{name}: cell {(row, col)} lies outside the {self.free_mask.shape} grid")
        if not self.free_mask[row, col]:
            raise ValueError(f"{name}: cell {(row, col)} is a wall")
        return row, col

    def _single_cell(self, name: str, cell: Cell | None, marks: list[Cell]) -> Cell:
        if cell is not None:
            return self._check_cell(name, cell)
        if len(marks) != 1:
            raise ValueError(f"{name}: the layout marks {len(marks)} such cells; pass exactly one as {name}=")
        return marks[0]

    # ------------------------------------------------------------------ gymnasium API
    @property
    def n_states(self) -> int:
        return int(self.observation_space.n)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict]:
        """Start in ``options["state"]`` when given, else in a uniformly drawn free cell."""
        super().reset(seed=seed)
        if options is not None and options.get("state") is not None:
            state = int(options["state"])
            if not 0 <= state < self.n_states:
                raise ValueError(f"options['state'] must lie in [0, {self.n_states}), got {state}")
            self.state = state
        else:
            self.state = int(self.np_random.integers(self.n_states))
        return self.state, self._info()

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        action = int(action)
        if not self.action_space.contains(action):
            raise ValueError(f"action must lie in [0, {len(MOVES)}), got {action}")
        # r(s, a) is the reward of the occupied cell; reward cells are absorbing, never terminal
        reward = float(self.cell_rewards[self.state])
        self.state = int(self.next_state[self.state, action])
        return self.state, reward, False, False, self._info()

    def _info(self) -> dict[str, Any]:
        row, col = self.cells[self.state]
        return {"cell": (int(row), int(col))}

    # ------------------------------------------------------------------ tabular view
    def to_mdp(self) -> TabularMDP:
        """The exact :class:`sb3_delayed.tabular.TabularMDP` of this maze (uniform initial state)."""
        import scipy.sparse as sp

        n_states, n_actions = self.next_state.shape
        rows = np.arange(n_states * n_actions)
        transitions = sp.csr_matrix(
            (np.ones(n_states * n_actions), (rows, self.next_state.reshape(-1))),
            shape=(n_states * n_actions, n_states),
        )
        rewards = np.repeat(self.cell_rewards[:, None], n_actions, axis=1)
        return TabularMDP(transitions, rewards)

    def distances_to(self, cell: Cell) -> np.ndarray:
        """Shortest-path length from every state to ``cell`` (reward cells treated as free), shape (S,)."""
        distance = _distances_from(self.free_mask, self._check_cell("cell", cell))
        return distance[self.cells[:, 0], self.cells[:, 1]]

    # ------------------------------------------------------------------ rendering
    def set_overlay(self, policy: np.ndarray | None = None, values: np.ndarray | None = None) -> None:
        """Draw a deterministic policy's arrows and/or a (S,) value map on the next ``render()``."""
        for name, array in (("policy", policy), ("values", values)):
            if array is not None and np.asarray(array).shape != (self.n_states,):
                raise ValueError(f"{name} must have shape ({self.n_states},), got {np.asarray(array).shape}")
        self._overlay = {"policy": policy, "values": values}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return maze_rgb_array(self, agent_state=self.state, **self._overlay)


class GridUMazeEnv(GridMazeEnv):
    """U-maze: a wide upper arm ending in the deceptive cell, a narrow lower arm in the best cell.

    The lower arm crosses a red penalty corridor just before the best cell. With gamma = 0.99 the
    optimum takes the deceptive cell from most of the upper arm; the long-run optimum always
    takes the best cell.
    """

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        kwargs.setdefault("layout", U_MAZE_LAYOUT)
        super().__init__(render_mode=render_mode, **kwargs)


class GridTMazeEnv(GridMazeEnv):
    """T-maze: a stem joining a bar whose left end is deceptive and right end best, behind a penalty."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        kwargs.setdefault("layout", T_MAZE_LAYOUT)
        super().__init__(render_mode=render_mode, **kwargs)


def random_maze_layout(
    height: int = 15,
    width: int = 21,
    maze_seed: int = 3,
    loop_fraction: float = 0.1,
    penalty_radius: int = 3,
) -> list[str]:
    """A connected random maze: a depth-first carved tree with a fraction of extra openings.

    The deceptive and the best cell are the two ends of a longest shortest path (found by two
    breadth-first searches); every free cell within ``penalty_radius`` steps of the best cell is a
    penalty cell, so the best reward lies behind a red patch whatever the route.

    :param height: rows of the grid, odd and >= 5 (walls included).
    :param width: columns of the grid, odd and >= 5 (walls included).
    :param maze_seed: seed of the carving; the same seed always gives the same maze.
    :param loop_fraction: share of the remaining inner walls knocked down to create loops.
    :param penalty_radius: steps around the best cell painted as penalty (0 for none).
    """
    for name, size in (("height", height), ("width", width)):
        if size < 5 or size % 2 == 0:
            raise ValueError(f"{name} must be an odd integer >= 5, got {size}")
    if not 0.0 <= loop_fraction <= 1.0:
        raise ValueError(f"loop_fraction must lie in [0, 1], got {loop_fraction}")
    if penalty_radius < 0:
        raise ValueError(f"penalty_radius must be >= 0, got {penalty_radius}")
    rng = np.random.default_rng(maze_seed)
    free = np.zeros((height, width), dtype=bool)
    # iterative depth-first carving on the odd lattice
    start = (1, 1)
    free[start] = True
    stack = [start]
    while stack:
        row, col = stack[-1]
        options = [
            (row + 2 * d_row, col + 2 * d_col)
            for d_row, d_col in MOVES
            if 0 < row + 2 * d_row < height - 1
            and 0 < col + 2 * d_col < width - 1
            and not free[row + 2 * d_row, col + 2 * d_col]
        ]
        if not options:
            stack.pop()
            continue
        nxt = options[rng.integers(len(options))]
        free[(row + nxt[0]) // 2, (col + nxt[1]) // 2] = True
        free[nxt] = True
        stack.append(nxt)
    # knock down inner walls that separate two free cells, to create loops
    candidates = [
        (row, col)
        for row in range(1, height - 1)
        for col in range(1, width - 1)
        if not free[row, col]
        and ((free[row - 1, col] and free[row + 1, col]) or (free[row, col - 1] and free[row, col + 1]))
    ]
    n_open = int(round(loop_fraction * len(candidates)))
    for index in rng.permutation(len(candidates))[:n_open]:
        free[candidates[index]] = True

    # deceptive and best cells: the ends of a longest shortest path
    first = tuple(int(v) for v in np.argwhere(free)[0])
    distance = _distances_from(free, first)
    deceptive = tuple(int(v) for v in np.unravel_index(np.argmax(distance), free.shape))
    distance = _distances_from(free, deceptive)
    best = tuple(int(v) for v in np.unravel_index(np.argmax(distance), free.shape))
    from_best = _distances_from(free, best)

    rows = []
    for row in range(height):
        line = []
        for col in range(width):
            if not free[row, col]:
                line.append("#")
            elif (row, col) == best:
                line.append("G")
            elif (row, col) == deceptive:
                line.append("B")
            elif 0 < from_best[row, col] <= penalty_radius:
                line.append("R")
            else:
                line.append(".")
        rows.append("".join(line))
    return rows


class GridRandomMazeEnv(GridMazeEnv):
    """A random connected maze, identical for the same ``maze_seed`` (see :func:`random_maze_layout`).

    :param maze_seed: seed of the maze; default 3.
    :param height: grid rows (odd, walls included).
    :param width: grid columns (odd, walls included).
    :param loop_fraction: share of inner walls knocked down to create loops.
    :param penalty_radius: steps around the best cell painted as penalty.
    """

    def __init__(
        self,
        maze_seed: int = 3,
        height: int = 15,
        width: int = 21,
        loop_fraction: float = 0.1,
        penalty_radius: int = 3,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        self.maze_seed = int(maze_seed)
        kwargs.setdefault(
            "layout", random_maze_layout(height, width, self.maze_seed, loop_fraction, penalty_radius)
        )
        super().__init__(render_mode=render_mode, **kwargs)
