"""The corridor of the paper's ablation: a deceptive reward at one end, the best at the other.

Cells ``0 .. n-1`` in a row. Cell 0 pays the deceptive reward (0.9), cell n-1 the best reward (1.0),
the penalty cells (990..1010 of 2000, inclusive) pay -1, the others 0. Actions: 0 = left, 1 = right.
The reward of a step is the reward of the cell the agent acts in, ``r(s, a) = R[s]``; both end cells
are absorbing (every action stays there, and keeps paying). Success from a cell: the policy,
followed from there, ends in cell n-1.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_delayed.tabular.corridor import LEFT, RIGHT, corridor_cell_rewards, corridor_mdp
from sb3_delayed.tabular.mdp import TabularMDP

__all__ = ["LEFT", "RIGHT", "CorridorEnv"]


class CorridorEnv(gym.Env):
    """A 1-D corridor with a deceptive end (cell 0), a best end (cell n-1) and a penalty zone.

    :param n_states: number of cells (at least 3).
    :param penalty_cells: first and last penalty cell (inclusive), inside ``1 .. n_states-2``;
        None for no penalty zone.
    :param best_reward: reward of cell n-1.
    :param deceptive_reward: reward of cell 0.
    :param penalty: reward of each penalty cell.
    :param render_mode: None or "ansi" (a one-line text picture).
    """

    metadata = {"render_modes": ["ansi"]}

    def __init__(
        self,
        n_states: int = 2000,
        penalty_cells: tuple[int, int] | None = (990, 1010),
        best_reward: float = 1.0,
        deceptive_reward: float = 0.9,
        penalty: float = -1.0,
        render_mode: str | None = None,
    ):
        super().__init__()
        # checks the arguments (the error names the bad one)
        cell_rewards = corridor_cell_rewards(n_states, penalty_cells, best_reward, deceptive_reward, penalty)
        n_states = len(cell_rewards)
        if penalty_cells is not None:
            penalty_cells = (int(penalty_cells[0]), int(penalty_cells[1]))
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.n_states = n_states
        self.penalty_cells = penalty_cells
        self.render_mode = render_mode
        self.cell_rewards = cell_rewards
        self.observation_space = spaces.Discrete(n_states)
        self.action_space = spaces.Discrete(2)
        self.state = 0

    @property
    def goal_states(self) -> np.ndarray:
        """The best cell, ``[n_states - 1]`` (for :func:`sb3_delayed.tabular.success_rate`)."""
        return np.array([self.n_states - 1])

    def next_state(self, state: int, action: int) -> int:
        """The successor cell; the two end cells are absorbing."""
        if state in (0, self.n_states - 1):
            return state
        return state - 1 if action == LEFT else state + 1

    def to_mdp(self) -> TabularMDP:
        """The exact :class:`~sb3_delayed.tabular.TabularMDP` (deterministic, uniform start)."""
        return corridor_mdp(self.cell_rewards)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start in ``options["state"]`` if given, else in a uniformly drawn cell."""
        super().reset(seed=seed)
        if options is not None and options.get("state") is not None:
            state = options["state"]
            if int(state) != state or not 0 <= state < self.n_states:
                raise ValueError(
                    f"options['state'] must be a cell in [0, {self.n_states - 1}], got {state!r}"
                )
            self.state = int(state)
        else:
            self.state = int(self.np_random.integers(self.n_states))
        return self.state, {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 (left) or 1 (right), got {action!r}")
        reward = float(self.cell_rewards[self.state])  # r(s, a) = R[s]
        self.state = self.next_state(self.state, int(action))
        return self.state, reward, False, False, {}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        picture = np.where(self.cell_rewards > 0, "+", np.where(self.cell_rewards < 0, "-", "."))
        picture[self.state] = "A"
        return "".join(picture.tolist())
