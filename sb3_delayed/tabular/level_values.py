"""Level values of the current policy during policy iteration, kept exact between greedy steps.

Both classes hold the state values ``V_d`` of the current deterministic policy, find the greedy
improvements (:meth:`improvements`) and switch actions (:meth:`set_actions`). The criterion's
action values come from the one-step decomposition

    Q_eta(s, a) = <1, w> r(s, a) + E_{s' ~ P(s, a)}[ <Gamma w, V(s')> ]

(``sum_d w_d Q_d`` with ``Q_d = r + E[sum_{i<=d} gamma_i V_i(s')]``, regrouped by level).

- :class:`SparseLevelValues` re-solves every level with a sparse LU after each greedy step.
- :class:`IncrementalGraphValues` (deterministic MDPs) re-solves only the states whose trajectory
  passes through a changed action: the others keep their values exactly, since their trajectories
  never meet a changed state. The affected states form a small functional graph whose paths either
  leave it (into states of known value) or close a new cycle, solved in closed form; only their
  predecessors need a new greedy comparison. A step touches a handful of states, so this path works
  on Python lists (cheaper than numpy calls on tiny arrays); when many states are affected it falls
  back to the vectorised full solve of :mod:`~sb3_delayed.tabular.functional_graph`.

Ties: an action replaces the current one only if ``q_best - q_current > rtol * max(|q_best|, |q_current|)``,
a purely relative tolerance (values reach 1e210, and values as small as 0.9^1000 are still exact).
"""

from __future__ import annotations

import math
import operator
from itertools import accumulate

import numpy as np
import scipy.sparse as sp

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.evaluation import check_finite_values, graph_state_levels, sparse_state_levels
from sb3_delayed.tabular.functional_graph import FunctionalGraph
from sb3_delayed.tabular.mdp import TabularMDP


def greedy_improvements(
    q_eta: np.ndarray, current_actions: np.ndarray, rtol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rows where the best action beats the current one by more than the relative tolerance.

    :return: (mask of the rows that change, their new actions: the first maximising action).
    """
    rows = np.arange(q_eta.shape[0])
    best_actions = np.argmax(q_eta, axis=1)
    best = q_eta[rows, best_actions]
    current = q_eta[rows, current_actions]
    improves = best - current > rtol * np.maximum(np.abs(best), np.abs(current))
    return improves, best_actions[improves]


class SparseLevelValues:
    """Exact level values by sparse LU solves after every step, for any MDP (deterministic policies)."""

    def __init__(self, mdp: TabularMDP, discount: DelayedDiscount, policy: np.ndarray, rtol: float):
        self.mdp = mdp
        self.gammas = discount.gammas
        self.rtol = rtol
        self.reward_weight = float(np.sum(discount.weights))  # <1, w>
        self.bootstrap_weights = discount.gamma_matrix @ discount.weights  # Gamma w
        self.level_weights = discount.weights
        self.policy = policy.copy()
        self._solve()

    def _solve(self) -> None:
        policy_matrix = self.mdp.policy_matrix(self.policy)
        policy_rewards = self.mdp.policy_rewards(self.policy)
        self.values = sparse_state_levels(policy_matrix, policy_rewards, self.gammas).T  # (S, D+1)
        check_finite_values(self.values)
        self.eta_value = self.values @ self.level_weights  # V_eta(s) = <w, V(s)>
        bootstrap_value = self.values @ self.bootstrap_weights  # <Gamma w, V(s)>
        self.q_eta = self.reward_weight * self.mdp.rewards + self.mdp.expected_next(bootstrap_value)

    def improvements(self, every_state: bool = False) -> tuple[list[int], list[int], list[int]]:
        """The greedy step: (states that change, their current actions, their new actions)."""
        improves, new_actions = greedy_improvements(self.q_eta, self.policy, self.rtol)
        states = np.flatnonzero(improves)
        return states.tolist(), self.policy[states].tolist(), new_actions.tolist()

    def set_actions(self, states: list[int], actions: list[int]) -> None:
        """Switch actions and re-solve every level."""
        self.policy[states] = actions
        self._solve()

    def current_policy(self) -> np.ndarray:
        return self.policy.copy()

    def state_values(self) -> np.ndarray:
        """``V_d(s)`` of the current policy, shape (D+1, S)."""
        return self.values.T.copy()


class IncrementalGraphValues:
    """Exact level values on a deterministic MDP, updated only where a changed action is reached.

    :param mdp: a deterministic MDP.
    :param discount: the delayed discount.
    :param policy: the deterministic starting policy (S,).
    :param rtol: relative tolerance of ties.
    :param max_affected: above this many affected states, re-solve everything (vectorised).
    """

    def __init__(
        self,
        mdp: TabularMDP,
        discount: DelayedDiscount,
        policy: np.ndarray,
        rtol: float,
        max_affected: int | None = None,
    ):
        n_states = mdp.n_states
        self.n_states = n_states
        self.n_actions = mdp.n_actions
        self.rtol = rtol
        self.successors = mdp.successors
        self.rewards = mdp.rewards
        self.gammas = discount.gammas
        self.gamma_list: list[float] = discount.gammas.tolist()
        self.log_gammas: list[float] = np.log(discount.gammas).tolist()
        self.reward_weight = float(np.sum(discount.weights))  # <1, w>
        self.bootstrap_weights = discount.gamma_matrix @ discount.weights  # Gamma w
        self.level_weights = discount.weights
        self.level_weight_list: list[float] = self.level_weights.tolist()
        self.bootstrap_weight_list: list[float] = self.bootstrap_weights.tolist()
        self.max_affected = max(32, n_states // 8) if max_affected is None else int(max_affected)
        # Python mirrors of the static tables
        self.successor_lists: list[list[int]] = self.successors.tolist()
        self.weighted_reward_lists: list[list[float]] = (self.reward_weight * self.rewards).tolist()
        self.reward_lists: list[list[float]] = self.rewards.tolist()
        # predecessors of each state over all actions (static)
        reverse = sp.csr_matrix(
            (
                np.ones(self.successors.size, dtype=np.int8),
                (self.successors.reshape(-1), np.repeat(np.arange(n_states), mdp.n_actions)),
            ),
            shape=(n_states, n_states),
        )
        reverse.sum_duplicates()
        self.predecessor_lists: list[list[int]] = [
            row.tolist() for row in np.split(reverse.indices, reverse.indptr[1:-1])
        ]
        self.policy: list[int] = np.asarray(policy).tolist()
        self.next_state: list[int] = [self.successor_lists[s][a] for s, a in enumerate(self.policy)]
        self.n_full_solves = 0
        self._solve_all()

    # ------------------------------------------------------------------ solves

    def _solve_all(self) -> None:
        """Vectorised solve of every level (closed form on the policy's functional graph)."""
        rows = np.arange(self.n_states)
        policy = np.asarray(self.policy)
        graph = FunctionalGraph(self.successors[rows, policy])
        values = graph_state_levels(graph, self.rewards[rows, policy], self.gammas).T  # (S, D+1)
        check_finite_values(values)
        self.eta_value = values @ self.level_weights  # V_eta(s) = <w, V(s)>, kept as numpy for L_eta
        self.values: list[list[float]] = values.tolist()
        self.bootstrap_value: list[float] = (values @ self.bootstrap_weights).tolist()  # <Gamma w, V(s)>
        self.candidates: set[int] | range = range(self.n_states)
        self.n_full_solves += 1

    def _affected_states(self, changed: list[int]) -> set[int] | None:
        """States whose trajectory under the new policy passes through a changed state (None if too many)."""
        next_state = self.next_state
        affected = set(changed)
        stack = list(changed)
        while stack:
            state = stack.pop()
            for predecessor in self.predecessor_lists[state]:
                if next_state[predecessor] == state and predecessor not in affected:
                    affected.add(predecessor)
                    stack.append(predecessor)
                    if len(affected) > self.max_affected:
                        return None
        return affected

    def _solve_cycle(self, cycle: list[int]) -> None:
        """Closed form on a new cycle c_0 -> .. -> c_{L-1} -> c_0, level by level."""
        length = len(cycle)
        rewards = [self.reward_lists[node][self.policy[node]] for node in cycle]
        bootstrap = [0.0] * length  # sum_{i<d} gamma_i V_i(c_k)
        levels = [[0.0] * len(self.gamma_list) for _ in cycle]
        for d, gamma in enumerate(self.gamma_list):
            # b_d(c_k) = r(c_k) + sum_{i<d} gamma_i V_i(c_{k+1})
            rhs = [rewards[k] + bootstrap[(k + 1) % length] for k in range(length)]
            # x(c_0) = sum_k gamma^k b(c_k) / (1 - gamma^L),  1 - gamma^L = -expm1(L log gamma)
            path_sum, power = 0.0, 1.0
            for value in rhs:
                path_sum += power * value
                power *= gamma
            level = [0.0] * length
            level[0] = path_sum / -math.expm1(length * self.log_gammas[d])
            for k in range(length - 1, 0, -1):
                level[k] = rhs[k] + gamma * level[(k + 1) % length]
            for k in range(length):
                levels[k][d] = level[k]
                bootstrap[k] += gamma * level[k]
        for node, node_levels in zip(cycle, levels, strict=True):
            self.values[node] = node_levels

    def _solve_affected(self, affected: set[int]) -> None:
        next_state, values, gammas = self.next_state, self.values, self.gamma_list
        solved: set[int] = set()
        for start in affected:
            if start in solved:
                continue
            path: list[int] = []
            position: dict[int, int] = {}
            state = start
            while state in affected and state not in solved and state not in position:
                position[state] = len(path)
                path.append(state)
                state = next_state[state]
            if state in position:  # the walk closed a new cycle inside the affected states
                cycle_start = position[state]
                self._solve_cycle(path[cycle_start:])
                solved.update(path[cycle_start:])
                path = path[:cycle_start]
            for node in reversed(path):
                # V_d(s) = r(s) + sum_{i<=d} gamma_i V_i(next(s))
                reward = self.reward_lists[node][self.policy[node]]
                bootstraps = accumulate(map(operator.mul, gammas, values[next_state[node]]))
                values[node] = [reward + bootstrap for bootstrap in bootstraps]
                solved.add(node)

    # ------------------------------------------------------------------ interface

    def improvements(self, every_state: bool = False) -> tuple[list[int], list[int], list[int]]:
        """The greedy step over the candidate states: (states that change, old actions, new actions).

        ``Q_eta(s, a) = <1, w> r(s, a) + <Gamma w, V(next(s, a))>``; only states with an action into a
        state whose values changed since the last step can change (``every_state``: check them all).
        """
        rtol, policy = self.rtol, self.policy
        bootstrap_value = self.bootstrap_value
        states, old_actions, new_actions = [], [], []
        for state in range(self.n_states) if every_state else self.candidates:
            successors = self.successor_lists[state]
            weighted_rewards = self.weighted_reward_lists[state]
            current_action = policy[state]
            current = weighted_rewards[current_action] + bootstrap_value[successors[current_action]]
            best, best_action = current, current_action
            for action, successor in enumerate(successors):
                q_value = weighted_rewards[action] + bootstrap_value[successor]
                if q_value > best:
                    best, best_action = q_value, action
            if best - current > rtol * max(abs(best), abs(current)):
                states.append(state)
                old_actions.append(current_action)
                new_actions.append(best_action)
        return states, old_actions, new_actions

    def set_actions(self, states: list[int], actions: list[int]) -> None:
        """Switch the actions of ``states`` and update the values of the states that reach them."""
        for state, action in zip(states, actions, strict=True):
            self.policy[state] = action
            self.next_state[state] = self.successor_lists[state][action]
        affected = self._affected_states(states)
        if affected is None:
            self._solve_all()
            return
        # no overflow check here: check_value_scale bounds every value below 1e300 beforehand
        self._solve_affected(affected)
        level_weights, bootstrap_weights = self.level_weight_list, self.bootstrap_weight_list
        affected_list = list(affected)
        eta_update = []
        for state in affected_list:
            node_levels = self.values[state]
            eta_update.append(sum(map(operator.mul, level_weights, node_levels)))  # <w, V(s)>
            # <Gamma w, V(s)>
            self.bootstrap_value[state] = sum(map(operator.mul, bootstrap_weights, node_levels))
        self.eta_value[affected_list] = eta_update
        candidates: set[int] = set()
        for state in affected_list:
            candidates.update(self.predecessor_lists[state])
        self.candidates = candidates

    def current_policy(self) -> np.ndarray:
        return np.asarray(self.policy, dtype=np.intp)

    def state_values(self) -> np.ndarray:
        """``V_d(s)`` of the current policy, shape (D+1, S)."""
        return np.asarray(self.values).T.copy()
