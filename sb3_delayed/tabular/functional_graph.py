"""Exact linear solves on a functional graph: ``x = b + gamma * x[next]``.

A deterministic policy in a deterministic MDP moves every state to a single successor, so its
transition matrix ``P_pi`` is a *functional graph*: each path ends in a cycle, with trees feeding
the cycles. ``(I - gamma P_pi) x = b`` then has a closed form computed in O(S log S) vectorised
work, instead of a sparse LU factorisation:

- on a cycle ``c_0 -> .. -> c_{L-1} -> c_0``: ``x(c_0) = sum_{k<L} gamma^k b(c_k) / (1 - gamma^L)``,
  with ``1 - gamma^L = -expm1(L log gamma)`` (no cancellation, even for gamma = 1 - 1e-14);
- on a tree node at depth n above its cycle entry e: ``x(s) = sum_{k<n} gamma^k b(s_k) + gamma^n x(e)``.

The path sums use pointer doubling: ``next^(2^j)`` tables and partial sums over 2^j steps.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


class FunctionalGraph:
    """Cycle and tree structure of the map ``s -> next[s]`` on ``{0, .., S-1}``.

    :param next_state: the successor of each state, int array (S,).
    """

    def __init__(self, next_state: np.ndarray):
        next_state = np.asarray(next_state, dtype=np.intp)
        n_states = next_state.size
        self.next_state = next_state
        self.n_states = n_states
        # cycles = strongly connected components with a cycle (size > 1, or a self-loop)
        graph = sp.csr_matrix(
            (np.ones(n_states, dtype=np.int8), next_state, np.arange(n_states + 1)),
            shape=(n_states, n_states),
        )
        _, labels = connected_components(graph, directed=True, connection="strong")
        component_sizes = np.bincount(labels)
        sizes = component_sizes[labels]
        self.on_cycle: np.ndarray = (sizes > 1) | (next_state == np.arange(n_states))
        # pointer tables next^(2^j), enough of them to jump over any path or cycle
        n_tables = max(1, int(n_states).bit_length())
        pointers = [next_state]
        for _ in range(n_tables - 1):
            pointers.append(pointers[-1][pointers[-1]])
        self.pointers: list[np.ndarray] = pointers
        # depth above the cycle (0 on cycles) by binary search from the top of the tables
        depth = np.zeros(n_states, dtype=np.intp)
        tree = np.flatnonzero(~self.on_cycle)
        last_tree_node = tree.copy()
        for j in range(n_tables - 1, -1, -1):
            jumped = pointers[j][last_tree_node]
            stay_in_tree = ~self.on_cycle[jumped]
            last_tree_node = np.where(stay_in_tree, jumped, last_tree_node)
            depth[tree] += stay_in_tree << j
        depth[tree] += 1
        # for tree nodes: the number of steps to the cycle; for cycle nodes: the cycle length
        self.steps: np.ndarray = np.where(self.on_cycle, sizes, depth)
        self.entry: np.ndarray = np.arange(n_states)
        self.entry[tree] = next_state[last_tree_node]

    def path_sums(self, values: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """``sum_{k < steps(s)} gamma^k values(next^k s)`` and ``gamma^steps(s)`` for every state."""
        totals = np.zeros(self.n_states)
        weights = np.ones(self.n_states)
        current = np.arange(self.n_states)
        partial = np.asarray(values, dtype=np.float64)  # sum over the 2^j steps from each state
        gamma_block = float(gamma)  # gamma^(2^j)
        for j, pointer in enumerate(self.pointers):
            take = ((self.steps >> j) & 1).astype(bool)
            if take.any():
                index = current[take]
                totals[take] += weights[take] * partial[index]
                weights[take] *= gamma_block
                current[take] = pointer[index]
            if j + 1 < len(self.pointers) and np.any(self.steps >> (j + 1)):
                # doubling: sum over 2^(j+1) steps = first 2^j steps + gamma^(2^j) * the next 2^j
                partial = partial + gamma_block * partial[pointer]
                gamma_block *= gamma_block
            else:
                break
        return totals, weights

    def solve(self, rhs: np.ndarray, gamma: float) -> np.ndarray:
        """The exact solution of ``x = rhs + gamma * x[next]``, i.e. ``(I - gamma P) x = rhs``."""
        totals, weights = self.path_sums(rhs, gamma)
        solution = np.empty(self.n_states)
        cycle = self.on_cycle
        # cycle: x(c) = sum_{k<L} gamma^k b(c_k) / (1 - gamma^L)
        one_minus_gamma_l = -np.expm1(self.steps[cycle] * np.log(gamma))
        solution[cycle] = totals[cycle] / one_minus_gamma_l
        # tree: x(s) = sum_{k<n} gamma^k b(s_k) + gamma^n x(entry)
        tree = ~cycle
        solution[tree] = totals[tree] + weights[tree] * solution[self.entry[tree]]
        return solution
