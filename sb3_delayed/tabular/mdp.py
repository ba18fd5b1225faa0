"""Finite MDPs with known dynamics, stored as one sparse (S*A, S) transition matrix."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

#: rows of a transition matrix (and of a stochastic policy) must sum to 1 within this
ROW_SUM_ATOL = 1e-9


def _check_distribution_rows(matrix: np.ndarray | sp.csr_matrix, describe_row, what: str) -> None:
    """Raise ``ValueError`` naming the first row that is negative, not finite or does not sum to 1."""
    if sp.issparse(matrix):
        data = matrix.data
        if not np.all(np.isfinite(data)):
            row = int(np.searchsorted(matrix.indptr, np.flatnonzero(~np.isfinite(data))[0], side="right") - 1)
            raise ValueError(f"{what}: the row of {describe_row(row)} holds a value that is not finite")
        if np.any(data < 0):
            row = int(np.searchsorted(matrix.indptr, np.flatnonzero(data < 0)[0], side="right") - 1)
            raise ValueError(f"{what}: the row of {describe_row(row)} holds a negative probability")
        sums = np.asarray(matrix.sum(axis=1)).reshape(-1)
    else:
        if not np.all(np.isfinite(matrix)):
            row = int(np.flatnonzero(~np.all(np.isfinite(matrix), axis=1))[0])
            raise ValueError(f"{what}: the row of {describe_row(row)} holds a value that is not finite")
        if np.any(matrix < 0):
            row = int(np.flatnonzero(np.any(matrix < 0, axis=1))[0])
            raise ValueError(f"{what}: the row of {describe_row(row)} holds a negative probability")
        sums = matrix.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_ATOL)
    if bad.size:
        row = int(bad[0])
        raise ValueError(
            f"{what}: the row of {describe_row(row)} sums to {sums[row]!r}, it must sum to 1 "
            f"(within {ROW_SUM_ATOL})"
        )


class TabularMDP:
    """A finite MDP with known transitions and rewards ``r(s, a)``.

    :param transitions: the dynamics ``P(s' | s, a)``, either a dense array of shape (S, A, S) or a
        ``scipy.sparse`` matrix of shape (S*A, S) whose row ``s*A + a`` is ``P(. | s, a)``.
    :param rewards: the expected reward ``r(s, a)`` of each state-action pair, shape (S, A).
    :param initial: the start distribution ``p_0``, shape (S,); default uniform over states.
    """

    def __init__(
        self,
        transitions: np.ndarray | sp.spmatrix | sp.sparray,
        rewards: np.ndarray,
        initial: np.ndarray | None = None,
    ):
        rewards = np.asarray(rewards, dtype=np.float64)
        if rewards.ndim != 2 or rewards.shape[0] == 0 or rewards.shape[1] == 0:
            raise ValueError(f"rewards must have shape (n_states, n_actions), got {rewards.shape}")
        n_states, n_actions = rewards.shape
        if not np.all(np.isfinite(rewards)):
            state, action = np.argwhere(~np.isfinite(rewards))[0]
            raise ValueError(f"rewards[{state}, {action}] = {rewards[state, action]!r} is not finite")

        if sp.issparse(transitions):
            matrix = sp.csr_matrix(transitions, dtype=np.float64)
            if matrix.shape != (n_states * n_actions, n_states):
                raise ValueError(
                    f"sparse transitions must have shape (n_states * n_actions, n_states) = "
                    f"({n_states * n_actions}, {n_states}) to match rewards {rewards.shape}, "
                    f"got {matrix.shape}"
                )
        else:
            dense = np.asarray(transitions, dtype=np.float64)
            if dense.shape != (n_states, n_actions, n_states):
                raise ValueError(
                    f"dense transitions must have shape (n_states, n_actions, n_states) = "
                    f"({n_states}, {n_actions}, {n_states}) to match rewards {rewards.shape}, "
                    f"got {dense.shape}"
                )
            matrix = dense.reshape(n_states * n_actions, n_states)

        def describe_row(row: int) -> str:
            return f"state {row // n_actions}, action {row % n_actions}"

        _check_distribution_rows(matrix, describe_row, "transitions")
        matrix = sp.csr_matrix(matrix)
        matrix.eliminate_zeros()
        matrix.sort_indices()

        if initial is None:
            initial = np.full(n_states, 1.0 / n_states)
        else:
            initial = np.asarray(initial, dtype=np.float64)
            if initial.shape != (n_states,):
                raise ValueError(f"initial must have shape (n_states,) = ({n_states},), got {initial.shape}")
            _check_distribution_rows(initial[None, :], lambda _: "the start distribution", "initial")

        #: S, the number of states
        self.n_states: int = int(n_states)
        #: A, the number of actions
        self.n_actions: int = int(n_actions)
        #: ``P(s' | s, a)`` as a CSR matrix of shape (S*A, S), row ``s*A + a``
        self.transitions: sp.csr_matrix = matrix
        #: ``r(s, a)``, float64, shape (S, A)
        self.rewards: np.ndarray = rewards
        #: the start distribution ``p_0``, shape (S,)
        self.initial: np.ndarray = initial
        self._successors: np.ndarray | None = None
        self._deterministic: bool | None = None

    # ------------------------------------------------------------------ structure

    @property
    def is_deterministic(self) -> bool:
        """True when every ``P(. | s, a)`` is a point mass (one successor per state-action pair)."""
        if self._deterministic is None:
            row_lengths = np.diff(self.transitions.indptr)
            self._deterministic = bool(np.all(row_lengths == 1))
            if self._deterministic:
                self._successors = self.transitions.indices.reshape(self.n_states, self.n_actions).astype(
                    np.intp
                )
        return self._deterministic

    @property
    def successors(self) -> np.ndarray:
        """The successor table ``s' = next(s, a)``, shape (S, A); only for deterministic MDPs."""
        if not self.is_deterministic:
            raise ValueError("successors is defined only for a deterministic MDP (one successor per (s, a))")
        return self._successors

    # ------------------------------------------------------------------ policies

    def check_policy(self, policy: np.ndarray, name: str = "policy") -> np.ndarray:
        """Validate a policy: an int array (S,) of actions or an (S, A) array of probabilities."""
        array = np.asarray(policy)
        if array.ndim == 1:
            if array.shape != (self.n_states,):
                raise ValueError(f"{name} must have shape ({self.n_states},), got {array.shape}")
            if not np.issubdtype(array.dtype, np.integer):
                if not np.all(np.isfinite(array)) or np.any(array != np.round(array)):
                    raise ValueError(f"{name} must hold integer actions, got dtype {array.dtype}")
            array = array.astype(np.intp)
            bad = np.flatnonzero((array < 0) | (array >= self.n_actions))
            if bad.size:
                raise ValueError(
                    f"{name}[{bad[0]}] = {array[bad[0]]} is not an action in [0, {self.n_actions - 1}]"
                )
            return array
        if array.ndim == 2:
            if array.shape != (self.n_states, self.n_actions):
                raise ValueError(
                    f"a stochastic {name} must have shape ({self.n_states}, {self.n_actions}), "
                    f"got {array.shape}"
                )
            array = array.astype(np.float64)
            _check_distribution_rows(array, lambda row: f"state {row}", name)
            return array
        raise ValueError(
            f"{name} must be an int array (S,) or an (S, A) array of probabilities, got {array.shape}"
        )

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_matrix:
        """The state transition matrix ``P_pi[s, s'] = sum_a pi(a|s) P(s'|s, a)``, sparse (S, S)."""
        policy = self.check_policy(policy)
        if policy.ndim == 1:
            return self.transitions[np.arange(self.n_states) * self.n_actions + policy]
        return self._policy_selector(policy) @ self.transitions

    def policy_rewards(self, policy: np.ndarray) -> np.ndarray:
        """The expected reward ``r_pi(s) = sum_a pi(a|s) r(s, a)``, shape (S,)."""
        policy = self.check_policy(policy)
        if policy.ndim == 1:
            return self.rewards[np.arange(self.n_states), policy]
        return np.einsum("sa,sa->s", policy, self.rewards)

    def _policy_selector(self, policy: np.ndarray) -> sp.csr_matrix:
        """The sparse (S, S*A) matrix with ``pi(a|s)`` at column ``s*A + a`` of row s."""
        rows = np.repeat(np.arange(self.n_states), self.n_actions)
        cols = np.arange(self.n_states * self.n_actions)
        return sp.csr_matrix(
            (policy.reshape(-1), (rows, cols)), shape=(self.n_states, self.n_states * self.n_actions)
        )

    def expected_next(self, state_values: np.ndarray) -> np.ndarray:
        """``E_{s' ~ P(s, a)}[v(s')]`` for every (s, a): (S,) -> (S, A), or (S, K) -> (S, A, K)."""
        values = np.asarray(state_values, dtype=np.float64)
        if self.is_deterministic:
            return values[self._successors]
        flat = self.transitions @ values
        return flat.reshape((self.n_states, self.n_actions) + values.shape[1:])

    def __repr__(self) -> str:
        kind = "deterministic" if self.is_deterministic else "stochastic"
        return f"TabularMDP(n_states={self.n_states}, n_actions={self.n_actions}, {kind})"
