"""Exact evaluation of the level values Q_0 .. Q_D of a stationary policy.

Level d is an ordinary gamma_d-discounted value of a policy-dependent reward:

    V_d = r_pi + P_pi (sum_{i<d} gamma_i V_i) + gamma_d P_pi V_d
    Q_d(s, a) = r(s, a) + E_{s' ~ P(s, a)}[ sum_{i<=d} gamma_i V_i(s') ]

so the levels are solved one after the other, each with one direct solve of
``(I - gamma_d P_pi) x = b_d`` in float64: a sparse LU factorisation (``scipy.sparse.linalg.splu``)
in general, or the closed form of :mod:`sb3_delayed.tabular.functional_graph` when both the MDP and
the policy are deterministic. No value iteration: it would need ~1/(1 - gamma) sweeps.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.functional_graph import FunctionalGraph
from sb3_delayed.tabular.mdp import TabularMDP

EvaluationMethod = Literal["auto", "graph", "sparse"]
#: values beyond this magnitude are refused: products and sums of them would overflow float64
MAX_VALUE = 1e300


def check_problem(mdp: TabularMDP, discount: DelayedDiscount) -> None:
    """``ValueError`` unless ``mdp`` is a ``TabularMDP`` and ``discount`` a ``DelayedDiscount``."""
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    if not isinstance(discount, DelayedDiscount):
        raise ValueError(f"discount must be a DelayedDiscount, got {type(discount).__name__}")


def check_value_scale(mdp: TabularMDP, discount: DelayedDiscount) -> float:
    """Bound on ``|Q_d|``: ``max |r| * prod_{i<=d} 1/(1-gamma_i)``; raise ``OverflowError`` when too large."""
    max_reward = float(np.max(np.abs(mdp.rewards)))
    with np.errstate(over="ignore"):
        scale = max_reward * float(np.max(discount.level_masses()))
    if not np.isfinite(scale) or scale > MAX_VALUE:
        raise OverflowError(
            f"values of order max|r| * prod_d 1/(1-gamma_d) = {scale:.3g} overflow float64 "
            f"(limit {MAX_VALUE:.0e}): use fewer levels or smaller discounts"
        )
    return scale


def check_finite_values(values: np.ndarray, what: str = "level values") -> None:
    """Raise ``OverflowError`` if evaluation produced a value that is not finite."""
    if not np.all(np.isfinite(values)):
        raise OverflowError(f"{what} overflowed float64 (not finite): the discounts are too close to 1")


def resolve_method(mdp: TabularMDP, policy: np.ndarray, method: EvaluationMethod) -> str:
    """Choose the solver: "graph" needs a deterministic MDP and a deterministic policy."""
    if method not in ("auto", "graph", "sparse"):
        raise ValueError(f"method must be 'auto', 'graph' or 'sparse', got {method!r}")
    graph_possible = mdp.is_deterministic and policy.ndim == 1
    if method == "graph" and not graph_possible:
        raise ValueError("method='graph' needs a deterministic MDP and a deterministic (S,) policy")
    if method == "auto":
        return "graph" if graph_possible else "sparse"
    return method


def sparse_state_levels(
    policy_matrix: sp.csr_matrix, policy_rewards: np.ndarray, gammas: np.ndarray
) -> np.ndarray:
    """State values ``V_d`` (D+1, S): one sparse LU solve per level, one factorisation per distinct gamma."""
    n_states = policy_rewards.size
    identity = sp.identity(n_states, format="csc")
    values = np.zeros((gammas.size, n_states))
    bootstrap = np.zeros(n_states)  # sum_{i<d} gamma_i V_i
    factor, factor_gamma = None, None
    for d, gamma in enumerate(gammas):
        if factor is None or gamma != factor_gamma:
            factor = splu(sp.csc_matrix(identity - gamma * policy_matrix))
            factor_gamma = gamma
        # b_d = r_pi + P_pi sum_{i<d} gamma_i V_i ;  (I - gamma_d P_pi) V_d = b_d
        rhs = policy_rewards + policy_matrix @ bootstrap
        values[d] = factor.solve(rhs)
        bootstrap = bootstrap + gamma * values[d]
    return values


def graph_state_levels(graph: FunctionalGraph, policy_rewards: np.ndarray, gammas: np.ndarray) -> np.ndarray:
    """State values ``V_d`` (D+1, S) on a functional graph (deterministic MDP and policy), exactly."""
    values = np.zeros((gammas.size, graph.n_states))
    bootstrap = np.zeros(graph.n_states)
    for d, gamma in enumerate(gammas):
        # b_d = r_pi + (sum_{i<d} gamma_i V_i)(next) ;  V_d = b_d + gamma_d V_d(next)
        rhs = policy_rewards + bootstrap[graph.next_state]
        values[d] = graph.solve(rhs, gamma)
        bootstrap = bootstrap + gamma * values[d]
    return values


def evaluate_state_levels(
    mdp: TabularMDP, discount: DelayedDiscount, policy: np.ndarray, method: EvaluationMethod = "auto"
) -> np.ndarray:
    """Exact state values ``V_d(s) = E_pi[sum_t Phi_d(t) r_t | s_0 = s]``, shape (D+1, S).

    :param mdp: the MDP.
    :param discount: the delayed discount (its gammas; the weights are not used).
    :param policy: an int array (S,) of actions or an (S, A) array of probabilities.
    :param method: "graph" (closed form, deterministic MDP and policy), "sparse" (LU) or "auto".
    """
    policy = mdp.check_policy(policy)
    check_value_scale(mdp, discount)
    method = resolve_method(mdp, policy, method)
    policy_rewards = mdp.policy_rewards(policy)
    if method == "graph":
        graph = FunctionalGraph(mdp.successors[np.arange(mdp.n_states), policy])
        values = graph_state_levels(graph, policy_rewards, discount.gammas)
    else:
        values = sparse_state_levels(mdp.policy_matrix(policy), policy_rewards, discount.gammas)
    check_finite_values(values)
    return values


def q_from_state_levels(mdp: TabularMDP, discount: DelayedDiscount, state_values: np.ndarray) -> np.ndarray:
    """``Q_d(s, a) = r(s, a) + E[sum_{i<=d} gamma_i V_i(s')]``: state values (D+1, S) -> (D+1, S, A)."""
    bootstrap = np.cumsum(discount.gammas[:, None] * state_values, axis=0)  # (D+1, S)
    next_bootstrap = mdp.expected_next(bootstrap.T)  # (S, A, D+1)
    return mdp.rewards[None, :, :] + np.moveaxis(next_bootstrap, -1, 0)


def evaluate_levels(
    mdp: TabularMDP, discount: DelayedDiscount, policy: np.ndarray, method: EvaluationMethod = "auto"
) -> np.ndarray:
    """Exact ``Q_0 .. Q_D`` of a stationary policy, shape (D+1, S, A).

    ``Q_d(s, a) = E[sum_t Phi_d(t) r_t | s_0 = s, a_0 = a]`` then following ``policy``; the value of
    the criterion eta is ``sum_d w_d Q_d``.

    :param mdp: the MDP.
    :param discount: the delayed discount.
    :param policy: an int array (S,) of actions or an (S, A) array of probabilities.
    :param method: "graph" (closed form, deterministic MDP and policy), "sparse" (LU) or "auto".
    """
    state_values = evaluate_state_levels(mdp, discount, policy, method)
    q_values = q_from_state_levels(mdp, discount, state_values)
    check_finite_values(q_values)
    return q_values
