"""The corridor of the paper's ablation as an exact MDP, and one call to solve it.

The corridor's rewards and dynamics live here, below the environments: the gymnasium
:class:`~sb3_delayed.envs.corridor.CorridorEnv` builds its cells and its ``to_mdp()`` from
:func:`corridor_cell_rewards` and :func:`corridor_mdp`, so the solvers never import the environments.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.evaluation import EvaluationMethod
from sb3_delayed.tabular.mdp import TabularMDP
from sb3_delayed.tabular.metrics import success_rate
from sb3_delayed.tabular.policy_iteration import DelayedPolicyIteration

#: the corridor's actions
LEFT, RIGHT = 0, 1


def corridor_cell_rewards(
    n_states: int = 2000,
    penalty_cells: tuple[int, int] | None = (990, 1010),
    best_reward: float = 1.0,
    deceptive_reward: float = 0.9,
    penalty: float = -1.0,
) -> np.ndarray:
    """The reward ``R[s]`` of every corridor cell, shape (n_states,), after checking the arguments.

    Cell 0 pays ``deceptive_reward``, cell ``n_states - 1`` pays ``best_reward``, the penalty cells
    (first and last, inclusive) pay ``penalty``, every other cell 0.

    :param n_states: number of cells (an integer >= 3).
    :param penalty_cells: first and last penalty cell, inside ``1 .. n_states-2``; None for none.
    :param best_reward: reward of cell n-1.
    :param deceptive_reward: reward of cell 0.
    :param penalty: reward of each penalty cell.
    :raises ValueError: on a bad size, penalty zone or non-finite reward, naming the argument.
    """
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
    for name, value in (
        ("best_reward", best_reward),
        ("deceptive_reward", deceptive_reward),
        ("penalty", penalty),
    ):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    rewards = np.zeros(n_states)
    if penalty_cells is not None:
        rewards[first : last + 1] = float(penalty)
    rewards[0] = float(deceptive_reward)
    rewards[-1] = float(best_reward)
    return rewards


def corridor_mdp(cell_rewards: np.ndarray) -> TabularMDP:
    """The exact corridor MDP for the given cell rewards (deterministic moves, uniform start).

    Action 0 moves left, 1 right; both end cells are absorbing; ``r(s, a) = R[s]``.

    :param cell_rewards: (n_states,) reward per cell, e.g. from :func:`corridor_cell_rewards`.
    """
    cell_rewards = np.asarray(cell_rewards, dtype=np.float64)
    if cell_rewards.ndim != 1 or len(cell_rewards) < 3:
        raise ValueError(f"cell_rewards must be a 1-D array of >= 3 cells, got shape {cell_rewards.shape}")
    n = len(cell_rewards)
    cells = np.arange(n)
    successors = np.stack([cells - 1, cells + 1], axis=1)
    successors[[0, -1]] = cells[[0, -1], None]  # absorbing ends
    transitions = sp.csr_matrix(
        (np.ones(2 * n), successors.reshape(-1), np.arange(2 * n + 1)), shape=(2 * n, n)
    )
    rewards = np.repeat(cell_rewards[:, None], 2, axis=1)
    return TabularMDP(transitions, rewards)


@dataclass
class CorridorSolution:
    """A corridor solve: the policy, its success rate and how policy iteration ended."""

    delay: int
    gamma: float
    policy: np.ndarray
    success_rate: float
    converged: bool
    cycle: bool
    n_iter: int
    seconds: float


def solve_corridor(
    delay: int = 5,
    gamma: float = 0.999,
    init: str | np.ndarray = "random",
    seed: int | None = None,
    method: EvaluationMethod = "auto",
    **corridor_kwargs,
) -> CorridorSolution:
    """Delayed policy iteration on the corridor with ``gamma_0 = .. = gamma_D = gamma``.

    :param delay: D >= 0.
    :param gamma: the common discount.
    :param init: "random", "geometric" or an array of actions (see :class:`DelayedPolicyIteration`).
    :param seed: seed of the random initial policy.
    :param method: evaluation method ("auto", "graph", "sparse").
    :param corridor_kwargs: keyword arguments of :func:`corridor_cell_rewards` (the same as
        :class:`~sb3_delayed.envs.corridor.CorridorEnv`'s).
    """
    if int(delay) != delay or delay < 0:
        raise ValueError(f"delay must be an integer >= 0, got {delay!r}")
    mdp = corridor_mdp(corridor_cell_rewards(**corridor_kwargs))
    goal_states = np.array([mdp.n_states - 1])
    discount = DelayedDiscount([gamma] * (int(delay) + 1))
    start = time.perf_counter()
    result = DelayedPolicyIteration(mdp, discount, init=init, seed=seed, method=method).solve()
    seconds = time.perf_counter() - start
    return CorridorSolution(
        delay=int(delay),
        gamma=float(gamma),
        policy=result.policy,
        success_rate=float(success_rate(mdp, result.policy, goal_states)),
        converged=result.converged,
        cycle=result.cycle,
        n_iter=result.n_iter,
        seconds=seconds,
    )
