"""Random transition arrays shared by the tabular tests."""

import numpy as np


def random_transitions(
    rng: np.random.Generator, n_states: int, n_actions: int, deterministic: bool
) -> np.ndarray:
    """(S, A, S) transition probabilities: one random successor per pair, or skewed random distributions."""
    if deterministic:
        transitions = np.zeros((n_states, n_actions, n_states))
        successors = rng.integers(n_states, size=(n_states, n_actions))
        transitions[np.arange(n_states)[:, None], np.arange(n_actions)[None, :], successors] = 1.0
        return transitions
    transitions = rng.random((n_states, n_actions, n_states)) ** 3
    return transitions / transitions.sum(axis=2, keepdims=True)
