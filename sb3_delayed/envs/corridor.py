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

LEFT, RIGHT = 0, 1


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
        if int(n_states) != n_states or n_states < 3:
            raise ValueError(f"n_states must be an integer >= 3, got {n_states!r}")
        n_states = int(n_states)
        if penalty_cells is not None:
            first, last = (int(cell) for cell in penalty_cells)
            if not 1 <= first <= last <= n_states - 2:
                raise ValueError(
                    f"penalty_cells must be (first, last) with 1 <= first <= last <= n_states - 2 = "
                    f"{n_states - 2}, got {tuple(penalty_cells)!r}"
                )
            penalty_cells = (first, last)
        for name, value in (
            ("best_reward", best_reward),
            ("deceptive_reward", deceptive_reward),
            ("penalty", penalty),
        ):
            if not np.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.n_states = n_states
        self.penalty_cells = penalty_cells
        self.render_mode = render_mode
        self.cell_rewards = np.zeros(n_states)
        if penalty_cells is not None:
            self.cell_rewards[penalty_cells[0] : penalty_cells[1] + 1] = float(penalty)
        self.cell_rewards[0] = float(deceptive_reward)
        self.cell_rewards[-1] = float(best_reward)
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

    def to_mdp(self):
        """The exact :class:`~sb3_delayed.tabular.TabularMDP` (deterministic, uniform start)."""
        import scipy.sparse as sp

        from sb3_delayed.tabular import TabularMDP

        n = self.n_states
        cells = np.arange(n)
        successors = np.stack([cells - 1, cells + 1], axis=1)
        successors[[0, -1]] = cells[[0, -1], None]  # absorbing ends
        transitions = sp.csr_matrix(
            (np.ones(2 * n), successors.reshape(-1), np.arange(2 * n + 1)), shape=(2 * n, n)
        )
        rewards = np.repeat(self.cell_rewards[:, None], 2, axis=1)
        return TabularMDP(transitions, rewards)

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
