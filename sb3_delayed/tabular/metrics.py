"""Exact finite-horizon metrics of (possibly non-stationary) policies: weighted return, average
reward and success rate. Everything is computed from the known dynamics, no sampling."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.functional_graph import FunctionalGraph
from sb3_delayed.tabular.mdp import TabularMDP


def _policy_schedule(
    mdp: TabularMDP, policies: np.ndarray, tail_policy: np.ndarray | None
) -> tuple[list[np.ndarray], np.ndarray]:
    """Split ``policies`` into the list of its first steps and the stationary policy that follows.

    Accepted: an int (S,) or float (S, A) array (stationary), an int (K, S) or float (K, S, A) array
    (policies[t] for t < K, then ``tail_policy``, default the last of them).
    """
    array = np.asarray(policies)
    integer = np.issubdtype(array.dtype, np.integer)
    stationary = array.ndim == (1 if integer else 2)
    if stationary:
        steps: list[np.ndarray] = []
        tail = mdp.check_policy(array, name="policies")
    else:
        if array.ndim != (2 if integer else 3) or array.shape[0] == 0:
            raise ValueError(
                "policies must be a policy (S,) or (S, A), or a non-empty sequence (K, S) or (K, S, A), "
                f"got shape {array.shape}"
            )
        steps = [mdp.check_policy(step, name=f"policies[{t}]") for t, step in enumerate(array)]
        tail = steps[-1] if tail_policy is None else None
    if tail_policy is not None:
        tail = mdp.check_policy(tail_policy, name="tail_policy")
    return steps, tail


def _start_distribution(mdp: TabularMDP, initial: np.ndarray | None) -> np.ndarray:
    if initial is None:
        return mdp.initial
    initial = np.asarray(initial, dtype=np.float64)
    if initial.shape != (mdp.n_states,) or np.any(initial < 0) or abs(initial.sum() - 1.0) > 1e-9:
        raise ValueError(f"initial must be a probability vector of shape ({mdp.n_states},)")
    return initial


def _step_weighted_values(
    mdp: TabularMDP,
    step_weights: np.ndarray,
    policies: np.ndarray,
    tail_policy: np.ndarray | None,
) -> np.ndarray:
    """``W_0(s) = E[sum_{t<T} c_t r_t | s_0 = s]`` by backward induction over T = len(step_weights) steps."""
    steps, tail = _policy_schedule(mdp, policies, tail_policy)
    horizon = step_weights.size
    # one (P_pi, r_pi) per distinct policy: the first steps, then the tail
    kernels = [(mdp.policy_matrix(step), mdp.policy_rewards(step)) for step in steps[:horizon]]
    tail_kernel = (mdp.policy_matrix(tail), mdp.policy_rewards(tail))
    values = np.zeros(mdp.n_states)
    for t in range(horizon - 1, -1, -1):
        policy_matrix, policy_rewards = kernels[t] if t < len(kernels) else tail_kernel
        # W_t = c_t r_pi_t + P_pi_t W_{t+1}
        values = step_weights[t] * policy_rewards + policy_matrix @ values
    return values


def weighted_return(
    mdp: TabularMDP,
    discount: DelayedDiscount | np.ndarray,
    policies: np.ndarray,
    horizon: int,
    tail_policy: np.ndarray | None = None,
    initial: np.ndarray | None = None,
    per_state: bool = False,
) -> float | np.ndarray:
    """The exact ``sum_{t < horizon} eta(t) E[r_t]``.

    :param mdp: the MDP.
    :param discount: the criterion eta (gammas and weights), or the step weights ``eta(t)`` themselves
        (an array of at least ``horizon`` entries).
    :param policies: a stationary policy ((S,) actions or (S, A) probabilities), or the policies of
        the first steps ((K, S) or (K, S, A)), followed by ``tail_policy``.
    :param horizon: number of steps T.
    :param tail_policy: the stationary policy after the first K steps (default: the last of them).
    :param initial: start distribution (default ``mdp.initial``).
    :param per_state: return the (S,) values from each start state instead of the scalar.
    """
    horizon = _check_horizon(horizon)
    step_weights = discount[:horizon] if isinstance(discount, np.ndarray) else discount.eta(horizon)
    values = _step_weighted_values(mdp, step_weights, policies, tail_policy)
    return values if per_state else float(_start_distribution(mdp, initial) @ values)


def average_reward(mdp: TabularMDP, policies: np.ndarray, horizon: int, **options: Any) -> float | np.ndarray:
    """The exact ``(1 / horizon) sum_{t < horizon} E[r_t]``: :func:`weighted_return` with the step weights
    ``1 / horizon``, and its keyword arguments (``tail_policy``, ``initial``, ``per_state``)."""
    horizon = _check_horizon(horizon)
    if horizon == 0:
        raise ValueError("horizon must be >= 1 for an average reward")
    return weighted_return(mdp, np.full(horizon, 1.0 / horizon), policies, horizon, **options)


def success_rate(
    mdp: TabularMDP,
    policy: np.ndarray,
    goal_states: np.ndarray,
    horizon: int | None = None,
    per_state: bool = False,
) -> float | np.ndarray:
    """Share of start states (uniform over all states) from which ``policy`` reaches a goal state.

    Goal cells are absorbing, so reaching one is ending in it. A deterministic trajectory reaches its
    final cycle within S steps, the default ``horizon`` (number of steps allowed).

    :param mdp: the MDP.
    :param policy: a deterministic policy (S,).
    :param goal_states: indices of the goal states.
    :param horizon: the number of steps allowed (default ``n_states``).
    :param per_state: return the (S,) boolean mask of successful start states (for a stochastic MDP:
        the probability of reaching a goal within ``horizon`` steps).
    """
    policy = mdp.check_policy(policy)
    if policy.ndim != 1:
        raise ValueError("success_rate needs a deterministic policy: an int array (S,) of actions")
    goals = np.zeros(mdp.n_states, dtype=bool)
    goal_states = np.asarray(goal_states, dtype=np.intp).reshape(-1)
    if goal_states.size == 0 or np.any((goal_states < 0) | (goal_states >= mdp.n_states)):
        raise ValueError(f"goal_states must be a non-empty list of states in [0, {mdp.n_states - 1}]")
    goals[goal_states] = True
    horizon = mdp.n_states if horizon is None else _check_horizon(horizon)
    if mdp.is_deterministic:
        reached = _reaches_within(mdp.successors[np.arange(mdp.n_states), policy], goals, horizon)
    else:
        # probability of having visited a goal: make goals absorbing and propagate backwards
        policy_matrix = mdp.policy_matrix(policy)
        reached = goals.astype(np.float64)
        for _ in range(horizon):
            reached = np.where(goals, 1.0, policy_matrix @ reached)
    return reached if per_state else float(np.mean(reached))


def _reaches_within(next_state: np.ndarray, goals: np.ndarray, horizon: int) -> np.ndarray:
    """Whether the deterministic path s_0 .. s_horizon from each state visits a goal (pointer doubling)."""
    graph = FunctionalGraph(next_state)
    n_states = next_state.size
    reached = np.zeros(n_states, dtype=bool)
    current = np.arange(n_states)
    window = goals.copy()  # a goal among the 2^j states from s
    remaining = horizon + 1  # states s_0 .. s_horizon
    for pointer in graph.pointers:
        if remaining & 1:
            reached |= window[current]
            current = pointer[current]
        remaining >>= 1
        if remaining == 0:
            break
        window = window | window[pointer]
    if remaining:  # horizon beyond the tables: every path is on its final cycle, which the tables cover
        reached |= window[current]
    return reached


def _check_horizon(horizon: int) -> int:
    if int(horizon) != horizon or horizon < 0:
        raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
    return int(horizon)
