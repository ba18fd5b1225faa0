"""One call to solve the corridor with delayed policy iteration and measure its success rate."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.evaluation import EvaluationMethod
from sb3_delayed.tabular.metrics import success_rate
from sb3_delayed.tabular.policy_iteration import DelayedPolicyIteration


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
    :param corridor_kwargs: keyword arguments of :class:`~sb3_delayed.envs.corridor.CorridorEnv`.
    """
    from sb3_delayed.envs.corridor import CorridorEnv

    if int(delay) != delay or delay < 0:
        raise ValueError(f"delay must be an integer >= 0, got {delay!r}")
    env = CorridorEnv(**corridor_kwargs)
    mdp = env.to_mdp()
    discount = DelayedDiscount([gamma] * (int(delay) + 1))
    start = time.perf_counter()
    result = DelayedPolicyIteration(mdp, discount, init=init, seed=seed, method=method).solve()
    seconds = time.perf_counter() - start
    return CorridorSolution(
        delay=int(delay),
        gamma=float(gamma),
        policy=result.policy,
        success_rate=float(success_rate(mdp, result.policy, env.goal_states)),
        converged=result.converged,
        cycle=result.cycle,
        n_iter=result.n_iter,
        seconds=seconds,
    )
